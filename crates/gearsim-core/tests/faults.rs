//! Fault kinds (issue 11), each against an independent answer: severity 0 is bit-identical
//! to a sound tooth; the cracked and the shortened tooth's stiffness against a hand
//! integration of the Annex A beam; a pit's stiffness loss and separation, a missing tooth's
//! load transfer and a broken tooth's early end of contact against a static solve of the
//! mesh written here, on the `rig` gearbox turning so slowly that it is in statics; and the
//! validation's errors.

mod common;

use common::short_run_bits;

use gearsim_core::annex_a::{self, ToothGeometry};
use gearsim_core::config::{DefectConfig, DefectKind};
use gearsim_core::solver::{self, contact};
use gearsim_core::{Model, ModelConfig, presets};

/// The `rig` preset with ideal gears (`scatter` off): each fault kind is checked against an
/// answer for otherwise ideal teeth (the manufacturing scatter has its own tests,
/// `tests/scatter.rs`).
fn rig() -> ModelConfig {
    let mut c = presets::rig();
    c.scatter = None;
    c
}

fn model(cfg: &ModelConfig) -> Model {
    gearsim_core::validate(cfg).unwrap_or_else(|e| panic!("{e}")).0
}

fn with_defect(d: DefectConfig) -> ModelConfig {
    let mut c = rig();
    c.defects = vec![d];
    c
}

fn defect(kind: DefectKind) -> DefectConfig {
    DefectConfig { gear: "gear1".into(), tooth: 1, kind, ..DefectConfig::default() }
}

#[test]
fn severity_zero_of_every_kind_is_bit_identical_to_a_sound_tooth() {
    let sound = short_run_bits(&rig());
    let mut none = rig();
    none.defects.clear();
    assert!(short_run_bits(&none) == sound, "no defect");
    let zero = [
        DefectConfig { crack_depth_ratio: Some(0.0), ..defect(DefectKind::Crack) },
        DefectConfig {
            pit_length_ratio: Some(0.0),
            pit_width_ratio: Some(0.3),
            ..defect(DefectKind::Pitting)
        },
        DefectConfig { broken_height_ratio: Some(0.0), ..defect(DefectKind::Broken) },
    ];
    for d in zero {
        let c = with_defect(d.clone());
        let m = model(&c);
        assert!(m.meshes.iter().all(|ms| ms.faults.is_empty()), "{d:?}");
        assert_eq!(m.gears[0].tooth_stiffness_n_m[0], 150e6);
        assert!(short_run_bits(&c) == sound, "{d:?}");
    }
}

/// Composite Simpson on `n` (even) intervals of the Annex A element's integrals
/// `k_ij = int E b t(z)^3 / 12 N_i'' N_j'' / L^3 dz`, condensed to the load point.
fn simpson_element(len: f64, e: f64, b: f64, t: impl Fn(f64) -> f64, n: usize) -> f64 {
    let (mut k33, mut k34, mut k44) = (0.0, 0.0, 0.0);
    for i in 0..=n {
        let z = i as f64 / n as f64;
        let w = if i == 0 || i == n {
            1.0
        } else if i % 2 == 1 {
            4.0
        } else {
            2.0
        };
        let c = w / (3.0 * n as f64) * e * b * t(z).powi(3) / 12.0 / len.powi(3);
        let (n3, n4) = (6.0 - 12.0 * z, len * (6.0 * z - 2.0));
        k33 += c * n3 * n3;
        k34 += c * n3 * n4;
        k44 += c * n4 * n4;
    }
    k33 - k34 * k34 / k44
}

/// The rig's gear 1 as an Annex A tooth: module 4.5 mm, standard 20 degree tooth.
fn rig_tooth() -> ToothGeometry {
    ToothGeometry::standard(presets::RIG_MODULE_M, 1.0)
}

/// The half-thickness of the Annex A beam of the rig's gear-1 tooth (root circle to pitch
/// circle, cut at radius `left`: through three points) at `s` from the root, and its length.
fn rig_beam(left: f64) -> (impl Fn(f64) -> f64, f64) {
    let g = rig_tooth();
    let z = 30;
    let rp = presets::RIG_MODULE_M * 15.0;
    let root = rp - 1.25 * presets::RIG_MODULE_M;
    let load = rp.min(left);
    let y: Vec<f64> = [root, 0.5 * (root + load), load]
        .iter()
        .map(|&r| annex_a::half_thickness(&g, z, r))
        .collect();
    let y = move |s: f64| {
        (2.0 * s * s - 3.0 * s + 1.0) * y[0]
            + 4.0 * s * (1.0 - s) * y[1]
            + s * (2.0 * s - 1.0) * y[2]
    };
    (y, load - root)
}

/// The rig beam cracked to the line `h_q` and cut at radius `left`, integrated by hand.
fn hand_tooth(h_q: f64, left: f64) -> f64 {
    let (y, len) = rig_beam(left);
    // The crack line meets the flank at a kink: a fine grid keeps Simpson's error small.
    simpson_element(len, 1.0, 1.0, |s| y(s) + y(s).min(h_q), 200_000)
}

#[test]
fn crack_stiffness_is_the_cracked_annex_a_beam_and_falls_with_depth() {
    let sound = hand_tooth(f64::INFINITY, f64::INFINITY);
    let mut last = f64::INFINITY;
    for (q, angle) in
        [(0.0, 45.0), (0.1, 45.0), (0.2, 45.0), (0.35, 45.0), (0.5, 45.0), (0.7, 45.0)]
            .into_iter()
            .chain([(0.3, 30.0), (0.3, 90.0), (0.9, 20.0)])
    {
        let c = with_defect(DefectConfig {
            crack_depth_ratio: Some(q),
            crack_angle_deg: Some(angle),
            ..defect(DefectKind::Crack)
        });
        let k = model(&c).gears[0].tooth_stiffness_n_m[0];
        // Crack tip line: the crack runs q 2 h_c at `angle` from the centre line, from the
        // widest section (found here by sampling).
        let (y, _) = rig_beam(f64::INFINITY);
        let h_c = (0..=100_000).map(|i| y(i as f64 / 1e5)).fold(0.0, f64::max);
        let h_q = h_c - q * 2.0 * h_c * angle.to_radians().sin();
        let expected = 150e6 * hand_tooth(h_q, f64::INFINITY) / sound;
        println!("crack q {q} at {angle} deg: k = {k:.6e} N/m, hand {expected:.6e}");
        assert!(((k - expected) / expected).abs() < 1e-6, "q {q}: {k} vs {expected}");
        if q == 0.0 {
            assert_eq!(k, 150e6);
        }
        if angle == 45.0 {
            assert!(k < last || q == 0.0, "q {q}: {k} not below {last}");
            last = k;
        }
    }
}

#[test]
fn a_tooth_broken_below_its_load_point_is_the_shortened_annex_a_beam() {
    let m = presets::RIG_MODULE_M;
    let (tip, root) = (m * 16.0, m * (15.0 - 1.25));
    let sound = hand_tooth(f64::INFINITY, f64::INFINITY);
    for h in [0.2, 0.5, 0.7] {
        let c = with_defect(DefectConfig {
            broken_height_ratio: Some(h),
            ..defect(DefectKind::Broken)
        });
        let k = model(&c).gears[0].tooth_stiffness_n_m[0];
        let left = tip - h * (tip - root);
        let expected = 150e6 * hand_tooth(f64::INFINITY, left) / sound;
        println!(
            "broken {h}: remaining tip {:.3} mm, k = {k:.6e} N/m, hand {expected:.6e}",
            left * 1e3
        );
        assert!(((k - expected) / expected).abs() < 1e-6, "{h}: {k} vs {expected}");
        // Above the pitch circle the beam to the load point is whole.
        assert_eq!(left > 15.0 * m, k == 150e6, "{h}");
    }
}

/// The rig turning slowly (motor at 0.5 rad/s, mesh 1 rolling 2.4 base pitches per second)
/// without flank friction, so that the mesh is in statics: its lowest mode (about 370 Hz,
/// 7 % damping) settles within 0.02 base pitches of roll. The motor follows the paper's
/// linear law: at 0.5 rad/s the Kloss curve's stable branch is 0.1 rad/s wide, which the
/// start-up swing of the train leaves.
fn slow_rig(defects: Vec<DefectConfig>, t_end_s: f64) -> ModelConfig {
    let mut c = rig();
    c.motor.synchronous_omega_rad_s = 0.5;
    c.motor.law = gearsim_core::config::MotorLaw::Linear;
    c.meshes.iter_mut().for_each(|m| m.friction_coefficient = 0.0);
    c.housing = None;
    c.tachos.clear();
    c.defects = defects;
    c.sim.t_end_s = t_end_s;
    c
}

/// One state of mesh 1: its position `s` [base pitches], the hub transmission error
/// `R_a phi_a - R_b phi_b` [m] and the force of each drive-flank pair by its driving tooth.
struct State {
    s: f64,
    te_m: f64,
    pairs: Vec<(usize, usize, f64)>,
}

impl State {
    fn load_n(&self) -> f64 {
        self.pairs.iter().map(|p| p.2).sum()
    }

    fn force_of(&self, tooth_a: usize) -> f64 {
        self.pairs.iter().filter(|p| p.0 == tooth_a).map(|p| p.2).sum()
    }
}

/// Mesh 1's states every 10 steps.
fn quasi_static(cfg: &ModelConfig) -> (Model, Vec<State>) {
    let m = model(cfg);
    let mut out = Vec::new();
    {
        let mut integ = solver::integrator(&m);
        let (ga, gb) = (&m.gears[0], &m.gears[1]);
        for step in 0..m.steps {
            integ.step().unwrap();
            if step % 10 != 0 {
                continue;
            }
            let (pa, pb) = (integ.dof(ga.chain, ga.dof).0, integ.dof(gb.chain, gb.dof).0);
            let pairs = integ
                .contacts(0)
                .iter()
                .filter(|c| c.sign > 0.0)
                .map(|c| (c.a, c.b - 30, c.force))
                .collect();
            out.push(State {
                s: contact::position(&m, &m.meshes[0], pa),
                te_m: ga.base_radius_m * pa - gb.base_radius_m * pb,
                pairs,
            });
        }
    }
    (m, out)
}

/// The static force of one pair of two teeth `k` in series with the Hertz contact `K
/// delta^n` (and a pit: `(1 - w) K delta^n + w K (delta - d)^n`) at a hub approach `x` past its
/// separation [m], by bisection.
fn pair_force(x: f64, k: f64, hertz_k: f64, pit: Option<(f64, f64)>) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    let contact = |delta: f64| match pit {
        None => hertz_k * delta.powf(1.5),
        Some((w, d)) => {
            (1.0 - w) * hertz_k * delta.powf(1.5) + w * hertz_k * (delta - d).max(0.0).powf(1.5)
        }
    };
    let (mut lo, mut hi) = (0.0, x * k / 2.0);
    for _ in 0..200 {
        let f = 0.5 * (lo + hi);
        let delta = x - 2.0 * f / k;
        if delta > 0.0 && contact(delta) > f { lo = f } else { hi = f }
    }
    0.5 * (lo + hi)
}

/// The static solve of mesh 1 at position `s` under load `w_n`: the hub approach `x` [m] at
/// which the pairs in the zone (each separated by the gap and the tip relief at its roll
/// position, those of `missing` driving teeth never touching) carry `w_n` together, and each
/// pair's force by driving tooth.
fn static_mesh(m: &Model, s: f64, w_n: f64, missing: Option<usize>) -> (f64, Vec<(usize, f64)>) {
    let mesh = &m.meshes[0];
    let (k, relief) = (m.gears[0].tooth_stiffness_n_m[5], mesh.relief.unwrap());
    let eps = mesh.contact_ratio;
    let pairs: Vec<(usize, f64)> = (s.floor() as i64 - 3..=s.floor() as i64)
        .filter(|&p| (0.0..eps).contains(&(s - p as f64)))
        .map(|p| (p.rem_euclid(30) as usize, mesh.gap_m + relief.at(s - p as f64, eps).0))
        .filter(|&(t, _)| Some(t) != missing)
        .collect();
    let total = |x: f64| -> f64 {
        pairs.iter().map(|&(_, e)| pair_force(x - e, k, mesh.hertz_k, None)).sum()
    };
    let (mut lo, mut hi) = (0.0, 1e-3);
    for _ in 0..200 {
        let x = 0.5 * (lo + hi);
        if total(x) < w_n { lo = x } else { hi = x }
    }
    let x = 0.5 * (lo + hi);
    (x, pairs.iter().map(|&(t, e)| (t, pair_force(x - e, k, mesh.hertz_k, None))).collect())
}

/// The states whose pair `pair` stands at roll positions in `range`.
fn at_roll(states: &[State], pair: f64, range: (f64, f64)) -> Vec<&State> {
    let v: Vec<&State> =
        states.iter().filter(|st| (range.0..range.1).contains(&(st.s - pair))).collect();
    assert!(v.len() > 20, "{} states in {range:?}", v.len());
    v
}

/// A missing tooth (tooth 4 of gear 1, pair 3 of mesh 1): where the pair would share the load
/// with its predecessor, that one carries all of it, deflected to the static answer of a
/// single pair; the missing tooth never touches, and where it would carry the load alone no
/// pair is left to (the gears separate until the next pair enters).
#[test]
fn a_missing_tooth_hands_its_load_to_its_neighbours_in_statics() {
    // Until pair 3 reaches 0.94 of its zone: alone there, it leaves the train without
    // contact, and in statics the driving gear would run through the driven one before the
    // next pair's zone begins (at speed the gap lasts a quarter of a millisecond).
    let t_end = 1.65;
    let (m, healthy) = quasi_static(&slow_rig(Vec::new(), t_end));
    let missing = DefectConfig { gear: "gear1".into(), tooth: 4, ..defect(DefectKind::Missing) };
    let (_, broken) = quasi_static(&slow_rig(vec![missing], t_end));
    assert!(broken.iter().all(|st| st.force_of(3) == 0.0));
    let mut worst: f64 = 0.0;
    for (states, gone) in [(&healthy, None), (&broken, Some(3))] {
        for st in at_roll(states, 3.0, (0.1, 0.55)) {
            let w = st.load_n();
            let (x, shares) = static_mesh(&m, st.s, w, gone);
            for (t, f) in shares {
                worst = worst.max((st.force_of(t) - f).abs() / w);
            }
            // The transmission error is the approach plus the hubs' own deflection.
            worst = worst.max((st.te_m - x).abs() / (x - m.meshes[0].gap_m));
            if gone.is_some() {
                assert_eq!(st.force_of(2), w, "the neighbour carries all");
            }
        }
    }
    let h = at_roll(&healthy, 3.0, (0.3, 0.31))[0];
    let b = at_roll(&broken, 3.0, (0.3, 0.31))[0];
    println!(
        "missing tooth, pair 3 at sigma 0.3: pair 2 carries {:.1} N of {:.1} N (healthy), {:.1} N of {:.1} N (missing); worst deviation from statics {worst:.2e}",
        h.force_of(2),
        h.load_n(),
        b.force_of(2),
        b.load_n()
    );
    assert!(h.force_of(2) < 0.8 * h.load_n());
    assert!(worst < 5e-3, "{worst}");
    // Alone in the zone, the missing pair leaves the mesh without contact.
    assert!(at_roll(&broken, 3.0, (0.65, 0.9)).iter().all(|st| st.pairs.is_empty()));
}

/// Roll position where the remaining tip circle of a gear-1 tooth (z 30) broken by `h` of its
/// height cuts the line of action: the end of its contact [base pitches from the pair's start].
fn broken_contact_end(m: &Model, h: f64) -> f64 {
    let p = m.meshes[0].path.unwrap();
    let module = presets::RIG_MODULE_M;
    let (tip, root) = (module * 16.0, module * (15.0 - 1.25));
    let left = tip - h * (tip - root);
    let rb = presets::rig_base_radius_m(30);
    ((left * left - rb * rb).sqrt() - p.start_m) / m.meshes[0].base_pitch_m
}

/// A tooth broken by 20 % of its height (tooth 3 of gear 1, pair 2) loses the end of its
/// path of contact: it carries its static share until the remaining tip passes the line of
/// action, nothing after, and the next pair then carries all.
#[test]
fn a_broken_tooth_ends_its_contact_early_and_the_next_pair_takes_the_load() {
    let t_end = 1.6;
    let cut_cfg =
        DefectConfig { tooth: 3, broken_height_ratio: Some(0.2), ..defect(DefectKind::Broken) };
    let (m, states) = quasi_static(&slow_rig(vec![cut_cfg], t_end));
    let cut = broken_contact_end(&m, 0.2);
    println!(
        "broken 20 %: contact ends at sigma = {cut:.4} (path ends at {:.4})",
        m.meshes[0].contact_ratio
    );
    assert!(cut > 1.1 && cut < 1.5, "{cut}");
    let mut worst: f64 = 0.0;
    for st in at_roll(&states, 2.0, (1.03, cut)) {
        let w = st.load_n();
        let (_, shares) = static_mesh(&m, st.s, w, None);
        for (t, f) in shares {
            worst = worst.max((st.force_of(t) - f).abs() / w);
        }
    }
    println!("before the cut: worst deviation from statics {worst:.2e}");
    assert!(worst < 5e-3, "{worst}");
    let after = at_roll(&states, 2.0, (cut, m.meshes[0].contact_ratio));
    assert!(after.iter().all(|st| st.force_of(2) == 0.0 && st.force_of(3) == st.load_n()));
}

/// A pit (tooth 3 of gear 1) in the single-contact zone of its pair. Over half the face
/// width and deeper than the flanks' approach, the Hertz contact keeps half its width: the
/// static contact deflection is `(W / ((1 - w) K))^(1/n)`; over the whole face and 5 um deep,
/// the flank is 5 um lower: the deflection is `(W / K)^(1/n) + d`. Either adds to the teeth's
/// `2 W / k` and the gap in the transmission error.
#[test]
fn a_pit_lowers_the_contact_stiffness_and_separates_the_flanks_where_it_lies() {
    let eps = model(&rig()).meshes[0].contact_ratio;
    let pit = |w: f64, d: f64| DefectConfig {
        tooth: 3,
        pit_center_ratio: Some(0.8 / eps),
        pit_length_ratio: Some(0.3 / eps),
        pit_width_ratio: Some(w),
        pit_depth_m: Some(d),
        ..defect(DefectKind::Pitting)
    };
    let t_end = 1.3;
    for (w, d) in [(0.5, 1e-3), (1.0, 5e-6), (0.0, 0.0)] {
        let defects = if w > 0.0 { vec![pit(w, d)] } else { Vec::new() };
        let (m, states) = quasi_static(&slow_rig(defects, t_end));
        let mesh = &m.meshes[0];
        let k = m.gears[0].tooth_stiffness_n_m[2];
        let mut worst: f64 = 0.0;
        for st in at_roll(&states, 2.0, (0.7, 0.9)) {
            let load = st.load_n();
            assert_eq!(st.force_of(2), load, "alone in contact");
            let contact_m = if w == 1.0 {
                (load / mesh.hertz_k).powf(1.0 / 1.5) + d
            } else {
                (load / ((1.0 - w) * mesh.hertz_k)).powf(1.0 / 1.5)
            };
            let expected = mesh.gap_m + 2.0 * load / k + contact_m;
            worst = worst.max((st.te_m - expected).abs() / (expected - mesh.gap_m));
        }
        println!("pit w {w} d {d}: worst deviation of the TE from statics {worst:.2e}");
        assert!(worst < 5e-3, "w {w}: {worst}");
        // Outside the patch the pitted flank is sound: before it, the flank contacts as in
        // a healthy mesh (same static answer).
        for st in at_roll(&states, 2.0, (0.3, 0.55)) {
            let (_, shares) = static_mesh(&m, st.s, st.load_n(), None);
            for (t, f) in shares {
                assert!((st.force_of(t) - f).abs() < 5e-3 * st.load_n(), "w {w}");
            }
        }
    }
}

/// The separation a pit over the whole face adds, read from the pair loop itself: `d` on
/// the drive flank of the pitted tooth's pairs inside the patch, nothing elsewhere.
#[test]
fn a_pit_adds_its_depth_to_the_separation_exactly_where_it_lies() {
    for (gear, first) in [("gear1", true), ("gear2", false)] {
        let (c_ratio, l_ratio, d) = (0.4, 0.2, 7e-6);
        let mut sound = rig();
        sound.defects.clear();
        let pitted = with_defect(DefectConfig {
            gear: gear.into(),
            tooth: 3,
            pit_center_ratio: Some(c_ratio),
            pit_length_ratio: Some(l_ratio),
            pit_width_ratio: Some(1.0),
            pit_depth_m: Some(d),
            ..defect(DefectKind::Pitting)
        });
        let (ms, mp) = (model(&sound), model(&pitted));
        let eps = ms.meshes[0].contact_ratio;
        // From the tooth's root end: the driving tooth rolls root first, the driven tip first.
        let centre = if first { c_ratio } else { 1.0 - c_ratio } * eps;
        let (lo, hi) = (centre - 0.5 * l_ratio * eps, centre + 0.5 * l_ratio * eps);
        let pair = if first { 2 } else { 2 + 20 * 3 }; // pair numbers using tooth index 2
        let mut inside = 0;
        for i in 0..2000 {
            let s = pair as f64 + eps * (i as f64 + 0.5) / 2000.0;
            let pos = contact::MeshPosition {
                s,
                s_rate: 0.0,
                zone: contact::zone(s, eps),
                lo_teeth: (
                    contact::tooth_of(contact::zone(s, eps).0, 30),
                    contact::tooth_of(contact::zone(s, eps).0, 20),
                ),
                hubs: [(0.0, 0.0); 2],
                edge_w: 0.0,
                eccentricity: None,
            };
            let flanks = |m: &Model| {
                let mut v = Vec::new();
                contact::for_each_flank(
                    m,
                    &m.meshes[0],
                    pos,
                    (0, 30),
                    |_, _| (0.0, 0.0),
                    |f| v.push(f),
                );
                v
            };
            for (a, b) in flanks(&ms).iter().zip(flanks(&mp)) {
                let sigma = s - b.m as f64;
                let tooth = if first { b.a } else { b.b - 30 };
                let here =
                    tooth == 2 && (lo..hi).contains(&sigma) && b.flank == contact::Flank::Drive;
                inside += usize::from(here);
                let expected = if here { a.delta - d } else { a.delta };
                assert_eq!(b.delta, expected, "{gear} s {s} pair {}", b.m);
                assert!(b.pit.is_none());
            }
        }
        assert!(inside > 200, "{inside}");
    }
}

#[test]
fn each_kind_names_its_bad_fields() {
    let err = |c: &ModelConfig| {
        gearsim_core::validate(c).err().map(|e| e.to_string()).unwrap_or_default()
    };
    let crack = |q: f64| {
        with_defect(DefectConfig { crack_depth_ratio: Some(q), ..defect(DefectKind::Crack) })
    };
    for (cfg, needles) in [
        (crack(0.8), vec!["`defects.0.crack_depth_ratio` = 0.8", "[0, 0.7071)"]),
        (crack(-0.1), vec!["defects.0.crack_depth_ratio", "-0.1"]),
        (
            with_defect(DefectConfig {
                crack_depth_ratio: Some(0.2),
                crack_angle_deg: Some(95.0),
                ..defect(DefectKind::Crack)
            }),
            vec!["defects.0.crack_angle_deg", "95", "(0, 90]"],
        ),
        (
            with_defect(DefectConfig {
                crack_depth_ratio: Some(0.2),
                pit_depth_m: Some(1e-5),
                ..defect(DefectKind::Crack)
            }),
            vec!["defects.0.pit_depth_m", "kind `crack`", "crack_depth_ratio, crack_angle_deg"],
        ),
        (
            with_defect(DefectConfig {
                size: Some(0.3),
                crack_depth_ratio: Some(0.2),
                ..defect(DefectKind::Crack)
            }),
            vec!["defects.0.size", "0.3", "kind `crack`"],
        ),
        (with_defect(defect(DefectKind::Crack)), vec!["defects.0.crack_depth_ratio", "needs"]),
        (
            with_defect(DefectConfig {
                size: Some(0.2),
                broken_height_ratio: Some(0.1),
                ..defect(DefectKind::Stiffness)
            }),
            vec![
                "defects.0.broken_height_ratio",
                "kind `stiffness`",
                "size, modulus_ratio, depth_ratio",
            ],
        ),
        (
            with_defect(DefectConfig {
                broken_height_ratio: Some(1.5),
                ..defect(DefectKind::Broken)
            }),
            vec!["defects.0.broken_height_ratio", "1.5", "[0, 1]"],
        ),
        (
            with_defect(DefectConfig {
                broken_height_ratio: Some(0.5),
                ..defect(DefectKind::Missing)
            }),
            vec!["defects.0.broken_height_ratio", "kind `missing`", "none"],
        ),
        (
            with_defect(DefectConfig {
                pit_length_ratio: Some(0.5),
                pit_center_ratio: Some(0.1),
                ..defect(DefectKind::Pitting)
            }),
            vec!["defects.0.pit_length_ratio", "0.5", "at most 0.2000"],
        ),
        (
            with_defect(DefectConfig {
                pit_length_ratio: Some(0.2),
                pit_width_ratio: Some(0.0),
                ..defect(DefectKind::Pitting)
            }),
            vec!["defects.0.pit_width_ratio", "(0, 1]"],
        ),
        (
            with_defect(DefectConfig {
                pit_length_ratio: Some(0.2),
                pit_depth_m: Some(0.0),
                ..defect(DefectKind::Pitting)
            }),
            vec!["defects.0.pit_depth_m", "> 0"],
        ),
    ] {
        let e = err(&cfg);
        for n in needles {
            assert!(e.contains(n), "`{n}` not in: {e}");
        }
    }
    // The paper's gears have no path of contact (their base pitches differ): a broken tooth
    // and a pit's default centre need one; a missing tooth does not.
    let mut paper = presets::paper();
    paper.defects[0] =
        DefectConfig { broken_height_ratio: Some(0.3), ..defect(DefectKind::Broken) };
    assert!(
        err(&paper).contains("defects.0.broken_height_ratio")
            && err(&paper).contains("path of contact")
    );
    paper.defects[0] = DefectConfig { pit_length_ratio: Some(0.2), ..defect(DefectKind::Pitting) };
    assert!(err(&paper).contains("defects.0.pit_center_ratio"), "{}", err(&paper));
    paper.defects[0] = defect(DefectKind::Missing);
    assert!(gearsim_core::validate(&paper).is_ok());
}

/// `--set defects.0.kind=...` on the presets (their `size = 0` placeholder is let through),
/// `spall` for `pitting`, several kinds on one case, one defect per tooth.
#[test]
fn kinds_from_overrides_and_toml() {
    let ideal = rig();
    let c =
        ideal.with_overrides(&["defects.0.kind=crack", "defects.0.crack_depth_ratio=0.3"]).unwrap();
    assert_eq!(c.defects[0].kind, DefectKind::Crack);
    assert!(model(&c).gears[0].tooth_stiffness_n_m[0] < 150e6);
    let c = ideal.with_overrides(&["defects.0.kind=missing"]).unwrap();
    assert_eq!(model(&c).meshes[0].faults.len(), 1);
    // The default kind is not written out: configs of the stiffness kind read back as before.
    assert!(!ideal.to_toml_string().contains("kind = "));
    let text = ideal.to_toml_string().replacen(
        "[[defects]]\n",
        "[[defects]]\nkind = \"spall\"\npit_length_ratio = 0.1\n",
        1,
    );
    let c = ModelConfig::from_toml_str(&text.replacen("size = 0.0\n", "", 1)).unwrap();
    assert_eq!(c.defects[0].kind, DefectKind::Pitting);
    assert!(ModelConfig::from_toml_str(&text.replacen("spall", "dent", 1)).is_err());
    let mut several = rig();
    several.defects = vec![
        DefectConfig { tooth: 1, crack_depth_ratio: Some(0.3), ..defect(DefectKind::Crack) },
        DefectConfig { tooth: 2, pit_length_ratio: Some(0.2), ..defect(DefectKind::Pitting) },
        DefectConfig { gear: "gear2".into(), tooth: 5, ..defect(DefectKind::Missing) },
        DefectConfig { gear: "gear3".into(), tooth: 7, size: Some(0.4), ..DefectConfig::default() },
    ];
    let m = model(&several);
    assert_eq!(m.meshes[0].faults.len(), 2);
    assert!((m.gears[2].tooth_stiffness_n_m[6] - 0.6 * 150e6).abs() < 1e-6);
    several.defects.push(DefectConfig { tooth: 2, ..defect(DefectKind::Missing) });
    let e = gearsim_core::validate(&several).err().unwrap().to_string();
    assert!(e.contains("defects.4.tooth") && e.contains("already has a defect"), "{e}");
}

/// Mesh 1's hub transmission error over the window of a loaded `rig` case with ideal gears and
/// the defect `d`, with the time, and gear 1's mean rotation frequency [Hz].
fn te_record(d: DefectConfig) -> (Vec<f64>, Vec<f64>, f64) {
    let mut c = with_defect(d);
    c.load.torque_n_m = 50.0;
    c.sim.t_end_s = 1.0;
    c.sim.steady_start_s = 0.4;
    c.sim.output_rate_hz = 20_000.0;
    let (m, _) = gearsim_core::validate(&c).unwrap_or_else(|e| panic!("{e}"));
    let mut buf = gearsim_core::signals::SignalBuffer::default();
    solver::simulate(&m, &mut buf).unwrap();
    let (t, from) = (&buf.t_s, buf.index_at(c.sim.steady_start_s));
    let w = buf.get("gear1_omega").unwrap()[from..].iter().sum::<f64>() / (t.len() - from) as f64;
    let te = buf.get("mesh1_te").unwrap()[from..].to_vec();
    (t[from..].to_vec(), te, w / (2.0 * std::f64::consts::PI))
}

/// The complex amplitude of `x` at `f_hz` (a discrete Fourier coefficient over the record).
fn line(t: &[f64], x: &[f64], f_hz: f64) -> (f64, f64) {
    let mean = x.iter().sum::<f64>() / x.len() as f64;
    let (mut re, mut im) = (0.0, 0.0);
    for (&ti, &xi) in t.iter().zip(x) {
        let (s, c) = (2.0 * std::f64::consts::PI * f_hz * ti).sin_cos();
        re += (xi - mean) * c;
        im -= (xi - mean) * s;
    }
    let n = x.len() as f64;
    (2.0 * re.hypot(im) / n, im.atan2(re))
}

/// An eccentric gear against its kinematics: a centre offset `e` turning with gear 1 moves
/// its drive flank by `e sin(phi + phase)` along the line of action. Gear 1 turns at 44 Hz,
/// far below the train's mesh modes (`gearsim modes --preset rig`: 400 Hz and up), so the
/// loaded mesh follows it quasi-statically: the hub transmission error gains a line at
/// gear 1's rotation of amplitude `e` (the contact force, hence the teeth's deflection,
/// changes by the few percent the train's inertia resists), and moving the entry's tooth by
/// k teeth turns that line's phase by `2 pi k / z`.
#[test]
fn an_eccentric_gear_moves_the_transmission_error_by_its_offset_once_per_turn() {
    let eccentric = |e: f64, tooth: u32| DefectConfig {
        tooth,
        eccentricity_m: Some(e),
        ..defect(DefectKind::Eccentric)
    };
    let (t, centred, f1) = te_record(eccentric(0.0, 1));
    let e = 20e-6;
    let mut lines = Vec::new();
    for tooth in [1, 8] {
        let (_, te, _) = te_record(eccentric(e, tooth));
        let diff: Vec<f64> = te.iter().zip(&centred).map(|(a, b)| a - b).collect();
        lines.push(line(&t, &diff, f1));
    }
    for &(amp, _) in &lines {
        assert!((amp / e - 1.0).abs() < 0.05, "line {amp:.4e} m against e = {e:e} m");
    }
    let turn = (lines[1].1 - lines[0].1).rem_euclid(2.0 * std::f64::consts::PI);
    let want = 2.0 * std::f64::consts::PI * 7.0 / 30.0;
    assert!((turn - want).abs() < 0.01, "phase turned {turn:.4} rad, want {want:.4}");
    // Severity 0 is a centred gear: no draws are made, bit-identical to a sound tooth.
    assert!(model(&with_defect(eccentric(0.0, 1))).gears.iter().all(|g| g.scatter.is_none()));
    assert!(short_run_bits(&with_defect(eccentric(0.0, 1))) == short_run_bits(&rig()));
}

/// Kind `eccentric`: its one field, its range, and a path of contact.
#[test]
fn an_eccentric_gear_names_its_bad_fields() {
    let err = |c: &ModelConfig| {
        gearsim_core::validate(c).err().map(|e| e.to_string()).unwrap_or_default()
    };
    let ecc = |e: Option<f64>| DefectConfig { eccentricity_m: e, ..defect(DefectKind::Eccentric) };
    let e = err(&with_defect(ecc(Some(2e-3))));
    assert!(e.contains("defects.0.eccentricity_m") && e.contains("[0, 1e-3]"), "{e}");
    let e = err(&with_defect(ecc(None)));
    assert!(e.contains("defects.0.eccentricity_m") && e.contains("needs"), "{e}");
    let e = err(&with_defect(DefectConfig { size: Some(0.2), ..ecc(Some(1e-5)) }));
    assert!(e.contains("defects.0.size") && e.contains("kind `eccentric`"), "{e}");
    let mut paper = presets::paper();
    paper.defects[0] = ecc(Some(1e-5));
    let e = err(&paper);
    assert!(e.contains("defects.0.kind") && e.contains("path of contact"), "{e}");
    // With the scatter on, the offset adds to the unit's drawn run-out as a vector.
    let mut unit = presets::rig();
    let drawn = model(&unit).gears[0].scatter.clone().unwrap();
    unit.defects = vec![ecc(Some(1e-5))];
    let both = model(&unit).gears[0].scatter.clone().unwrap();
    let (x, y) = (
        drawn.eccentricity_m * drawn.eccentricity_phase_rad.cos() + 1e-5,
        drawn.eccentricity_m * drawn.eccentricity_phase_rad.sin(),
    );
    assert!((both.eccentricity_m - x.hypot(y)).abs() < 1e-15, "{both:?}");
    assert_eq!(both.pitch_m, drawn.pitch_m);
}
