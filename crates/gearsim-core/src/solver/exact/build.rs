//! Assembly of exact-split from a model: the tooth classes and the teeth's own states, each
//! chain's state layout and its state matrix `A` (shaft stiffness and damping, the classes'
//! rim-following states and `W`, the motor lag, the load and its sine, the constant 1) with its
//! propagators, the columns of `M^-1` through which hub and load torques kick a chain, and the
//! other parts at their initial state. Everything here runs once, in `ExactSplit::new`.

use nalgebra::DMatrix;

use super::chain::ChainSys;
use super::drive::Drive;
use super::fixes::Fixes;
use super::mesh::{self, MeshSys};
use super::sampling::StepMeans;
use super::teeth::{OwnStates, ToothProp};
use super::train::{Class, GearIx, Train};
use crate::config::MotorLaw;
use crate::model::{MAX_TOOTH_OMEGA_DT, Model};

/// The parts of an exact-split integrator for a model, at its initial state.
pub(super) struct Parts {
    pub train: Train,
    pub meshes: Vec<MeshSys>,
    pub fixes: Fixes,
    pub means: StepMeans,
    pub drive: Drive,
}

/// Builds the parts for `model`: the tooth classes and the teeth's own states, each chain's
/// exact system (one matrix exponential per chain and level), the hub and load kick columns,
/// the meshes' mobilities, the stiffness fixes and the probes, with the teeth that the probes
/// and the fixes read every sub-step held.
pub(super) fn parts(model: &Model) -> Parts {
    let (mut classes, tooth_class, own) = tooth_classes(model);
    let (chains, minvs): (Vec<ChainSys>, Vec<DMatrix<f64>>) =
        (0..model.chains.len()).map(|ci| chain_system(model, ci, &mut classes)).unzip();
    let fixes = Fixes::new(model, &tooth_class, &own);
    let gears: Vec<GearIx> = model
        .gears
        .iter()
        .enumerate()
        .map(|(gi, g)| GearIx {
            chain: g.chain,
            dof: g.dof,
            r: g.base_radius_m,
            first_tooth: crate::solver::first_tooth(model, gi),
            m: g.tooth_mass_kg,
            kick: hub_kick(model, gi, &classes, chains[g.chain].dim, &minvs[g.chain]),
        })
        .collect();
    let compliance =
        model.gears.iter().flat_map(|g| g.tooth_stiffness_n_m.iter().map(|k| 1.0 / k)).collect();
    let ringing = tooth_ringing(model);
    let mut train = Train { chains, classes, gears, tooth_class, own, compliance, ringing };
    let means = StepMeans::new(model, &mut train);
    let random_load = model.operating.random_load.is_some().then(|| {
        let ci = model.chains.iter().position(|c| c.load_dof.is_some()).expect("a load DOF");
        let dof = model.chains[ci].load_dof.expect("load DOF");
        (ci, dof_kick(model, ci, dof, &train.classes, train.chains[ci].dim, &minvs[ci]))
    });
    let mut meshes = Vec::with_capacity(model.meshes.len());
    for mesh in &model.meshes {
        let (ga, gb) = (&model.gears[mesh.driving], &model.gears[mesh.driven]);
        let mut mobility = ga.base_radius_m.powi(2) * minvs[ga.chain][(ga.dof, ga.dof)]
            + gb.base_radius_m.powi(2) * minvs[gb.chain][(gb.dof, gb.dof)];
        if ga.chain == gb.chain {
            mobility -=
                2.0 * ga.base_radius_m * gb.base_radius_m * minvs[ga.chain][(ga.dof, gb.dof)];
        }
        let frozen = model
            .config
            .sim
            .freeze_pairs
            .then(|| mesh::position(model, mesh, &train, None, None, None).zone);
        let inv_mu = 1.0 / ga.tooth_mass_kg + 1.0 / gb.tooth_mass_kg;
        meshes.push(MeshSys::new(mobility, inv_mu, frozen));
    }
    fixes.hold(&mut train.own);
    Parts { train, meshes, fixes, means, drive: Drive::new(random_load) }
}

/// Tooth classes: per gear, teeth with bitwise-equal stiffness before the manufacturing
/// scatter share a class (so that the scatter does not give every tooth a class of its own
/// and the chain systems four states per tooth; see `fixes`). Returns the classes
/// (without their place in the chain state yet), each global tooth's class, and the teeth's
/// own states, whose propagator is their class's or, when the scatter moved a tooth's
/// stiffness, its own.
fn tooth_classes(model: &Model) -> (Vec<Class>, Vec<usize>, OwnStates) {
    let dt = model.dt_s();
    let mut classes: Vec<Class> = Vec::new();
    let (mut tooth_class, mut props, mut class_prop, mut prop_of) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for (gi, g) in model.gears.iter().enumerate() {
        let (m, c) = (g.tooth_mass_kg, g.tooth_damping_n_s_m);
        for (&k, &k_own) in g.unscattered_stiffness_n_m().iter().zip(&g.tooth_stiffness_n_m) {
            let same = |c: &Class| c.gear == gi && c.k.to_bits() == k.to_bits();
            let ci = match classes.iter().position(same) {
                Some(ci) => ci,
                None => {
                    classes.push(Class { gear: gi, chain: g.chain, k, count: 0, base: 0 });
                    props.push(ToothProp::new(k, c, m, dt));
                    class_prop.push(props.len() - 1);
                    classes.len() - 1
                }
            };
            classes[ci].count += 1;
            tooth_class.push(ci);
            if k_own == k {
                prop_of.push(class_prop[ci]);
            } else {
                props.push(ToothProp::new(k_own, c, m, dt));
                prop_of.push(props.len() - 1);
            }
        }
    }
    let own = OwnStates::new(props, prop_of, tooth_class.clone(), class_prop, dt);
    (classes, tooth_class, own)
}

/// Where the extra states of a chain sit after its `2 n` angles and speeds.
struct ChainLayout {
    dim: usize,
    motor: Option<usize>,
    load_sine: Option<usize>,
    one: usize,
}

/// Lays out chain `ci`'s state and gives its classes their place in it.
fn chain_layout(model: &Model, ci: usize, classes: &mut [Class]) -> ChainLayout {
    let ch = &model.chains[ci];
    let mut dim = 2 * ch.dofs();
    for c in classes.iter_mut().filter(|c| c.chain == ci) {
        c.base = dim;
        dim += 4;
    }
    let motor = (model.motor.chain == ci && model.motor.enabled).then(|| {
        dim += 1;
        dim - 1
    });
    let load_sine = (ch.load_dof.is_some() && model.config.load.amplitude_n_m > 0.0).then(|| {
        dim += 2;
        dim - 2
    });
    ChainLayout { dim: dim + 1, motor, load_sine, one: dim }
}

/// The generalised forces on chain `ci`'s DOFs as linear functions of its state (`dofs x dim`),
/// and `M^-1` times them: each DOF's acceleration. Also returns `M^-1`.
fn chain_accelerations(
    model: &Model,
    ci: usize,
    lay: &ChainLayout,
    classes: &[Class],
) -> (DMatrix<f64>, DMatrix<f64>) {
    let ch = &model.chains[ci];
    let cfg = &model.config;
    let n = ch.dofs();
    let mut f = DMatrix::<f64>::zeros(n, lay.dim);
    for i in 0..n {
        for j in 0..n {
            f[(i, j)] -= ch.stiffness[(i, j)];
            f[(i, n + j)] -= ch.damping[(i, j)];
        }
    }
    for c in classes.iter().filter(|c| c.chain == ci) {
        let gear = &model.gears[c.gear];
        let (r, damping) = (gear.base_radius_m, gear.tooth_damping_n_s_m);
        let (b, d) = (c.base, gear.dof);
        f[(d, b)] += r * c.count as f64 * c.k;
        f[(d, b + 1)] += r * c.count as f64 * damping;
        f[(d, b + 2)] += r * c.k;
        f[(d, b + 3)] += r * damping;
    }
    if let (Some(mi), Some(d)) = (lay.motor, ch.motor_dof) {
        f[(d, mi)] += 1.0;
    }
    if let Some(d) = ch.load_dof {
        f[(d, lay.one)] -= cfg.load.torque_n_m;
        if let Some(s) = lay.load_sine {
            f[(d, s)] -= cfg.load.amplitude_n_m;
        }
    }
    let minv =
        ch.mass.clone().cholesky().expect("chain mass matrix is positive definite").inverse();
    (&minv * &f, minv)
}

/// The state matrix `A` of chain `ci` (`x' = A x`), given its accelerations.
fn chain_matrix(
    model: &Model,
    ci: usize,
    lay: &ChainLayout,
    classes: &[Class],
    acc: &DMatrix<f64>,
) -> DMatrix<f64> {
    let n = model.chains[ci].dofs();
    let dim = lay.dim;
    let mut a = DMatrix::<f64>::zeros(dim, dim);
    for i in 0..n {
        a[(i, n + i)] = 1.0;
        for j in 0..dim {
            a[(n + i, j)] = acc[(i, j)];
        }
    }
    for c in classes.iter().filter(|c| c.chain == ci) {
        let gear = &model.gears[c.gear];
        let (m, damping, r) = (gear.tooth_mass_kg, gear.tooth_damping_n_s_m, gear.base_radius_m);
        let b = c.base;
        a[(b, b + 1)] = 1.0;
        for j in 0..dim {
            a[(b + 1, j)] = -r * acc[(gear.dof, j)];
        }
        a[(b + 1, b)] -= c.k / m;
        a[(b + 1, b + 1)] -= damping / m;
        a[(b + 2, b + 3)] = 1.0;
        a[(b + 3, b + 2)] = -c.k / m;
        a[(b + 3, b + 3)] = -damping / m;
    }
    if let (Some(mi), Some(d)) = (lay.motor, model.chains[ci].motor_dof) {
        let mo = &model.motor;
        a[(mi, mi)] = -1.0 / mo.d_v;
        // The linear law is linear in the speed: inside the exact system. The Kloss law's
        // M_s(omega) / d_v is a kick (`motor_rate`).
        if mo.law == MotorLaw::Linear {
            a[(mi, lay.one)] = mo.c_v * mo.w0_rad_s / mo.d_v;
            a[(mi, n + d)] = -mo.c_v / mo.d_v;
        }
    }
    if let Some(s) = lay.load_sine {
        let w = 2.0 * std::f64::consts::PI * model.config.load.frequency_hz;
        a[(s, s + 1)] = w;
        a[(s + 1, s)] = -w;
    }
    a
}

/// Chain `ci`'s exact system: propagators for every sub-cycling level and the initial state,
/// and `M^-1`.
fn chain_system(model: &Model, ci: usize, classes: &mut [Class]) -> (ChainSys, DMatrix<f64>) {
    let lay = chain_layout(model, ci, classes);
    let (acc, minv) = chain_accelerations(model, ci, &lay, classes);
    let a = chain_matrix(model, ci, &lay, classes, &acc);
    let ch = &model.chains[ci];
    let n = ch.dofs();
    let mut x = vec![0.0; lay.dim];
    for i in 0..n {
        x[n + i] = ch.initial_omega_rad_s;
    }
    if let Some(mi) = lay.motor {
        x[mi] = model.motor.steady_torque_n_m(ch.initial_omega_rad_s);
    }
    if let Some(s) = lay.load_sine {
        x[s + 1] = 1.0;
    }
    x[lay.one] = 1.0;
    let sys = ChainSys::new(&a, model.dt_s(), &acc, &ch.damping, lay.motor, &x);
    (sys, minv)
}

/// The hub-kick column of gear `g` (see [`GearIx::kick`]).
fn hub_kick(
    model: &Model,
    g: usize,
    classes: &[Class],
    dim: usize,
    minv: &DMatrix<f64>,
) -> Vec<f64> {
    let gear = &model.gears[g];
    dof_kick(model, gear.chain, gear.dof, classes, dim, minv)
}

/// The state change of chain `ci` per unit angular impulse on its DOF `dof`: the speeds by
/// `M^-1`, and the rim-following tooth states of the chain's gears by their hubs' share.
fn dof_kick(
    model: &Model,
    ci: usize,
    dof: usize,
    classes: &[Class],
    dim: usize,
    minv: &DMatrix<f64>,
) -> Vec<f64> {
    let n = minv.nrows();
    let mut kick = vec![0.0; dim];
    for j in 0..n {
        kick[n + j] = minv[(j, dof)];
    }
    for c in classes.iter().filter(|c| c.chain == ci) {
        let owner = &model.gears[c.gear];
        kick[c.base + 1] = -owner.base_radius_m * minv[(owner.dof, dof)];
    }
    kick
}

/// Each global tooth's `w^2 = k / m` in the units of the sub-step criterion (`k_c / mu`,
/// compared with `(theta_max / h)^2`): scaled by `(theta_max / MAX_TOOTH_OMEGA_DT)^2`, so that a
/// tooth in contact cuts the step until `w h <= MAX_TOOTH_OMEGA_DT`. Kicked once a step while
/// it turns about half a cycle per step, a tooth is pumped by its own contact (docs/model.md,
/// "A tooth the step must resolve"). `None` when no tooth needs it.
fn tooth_ringing(model: &Model) -> Option<Vec<f64>> {
    let scale = (super::subcycling::theta_max(model) / MAX_TOOTH_OMEGA_DT).powi(2);
    let w2: Vec<f64> = model.gears.iter().flat_map(|g| g.tooth_omega_sq()).collect();
    let limit = (MAX_TOOTH_OMEGA_DT / model.dt_s()).powi(2);
    w2.iter().any(|&w2| w2 > limit).then(|| w2.iter().map(|w2| w2 * scale).collect())
}

#[cfg(test)]
mod tests {
    use super::super::chain::AVX_ROW_MID;
    use super::super::subcycling::LEVELS;
    use super::*;

    /// The scatter's fixes are cut into runs that cover them in order, each of one gear and
    /// one tooth class: the condition for a run's register-held sums to make the additions of
    /// the fixes one by one. A defect in the middle of a gear (its own class) splits that
    /// gear's fixes into three runs.
    #[test]
    fn fix_runs_cover_the_fixes_by_gear_and_class() {
        let mut cfg = crate::presets::rig();
        cfg.defects[0].gear = "gear1".into();
        cfg.defects[0].tooth = 12;
        cfg.defects[0].size = Some(0.5);
        let model = Model::new(&cfg).expect("valid").0;
        let s = parts(&model);
        assert_eq!(s.fixes.count(), 100, "the preset's scatter gives every tooth its own k");
        let mut next = 0;
        for run in s.fixes.runs() {
            assert_eq!(run.fixes().start, next);
            assert!(!run.fixes().is_empty());
            assert_eq!(run.teeth.len(), run.fixes().len());
            next = run.fixes().end;
            for t in run.teeth.clone() {
                assert_eq!(s.train.tooth_class[t], run.class);
            }
            for t in run.teeth.start..run.teeth.end - 1 {
                assert!(s.train.own.props_follow(t), "tooth {t}");
            }
        }
        assert_eq!(next, s.fixes.count());
        let runs_of =
            |g: usize| s.fixes.runs().iter().filter(|r| s.train.classes[r.class].gear == g).count();
        assert_eq!([runs_of(0), runs_of(1), runs_of(2), runs_of(3)], [3, 1, 1, 1]);
    }

    /// A chain's drift (dense rows in register blocks, the sparse rows after them over their
    /// nonzeros) gives the row-by-row dense product `exp(A h) x` to the bit, at every
    /// sub-cycling level, for states with zeros of both signs and of every magnitude, in the
    /// portable copy and (where the CPU has it) the AVX copy; and the paper's middle chain
    /// has sparse rows to skip.
    #[test]
    fn the_split_propagator_is_the_dense_product() {
        let mut cfg = crate::presets::paper();
        cfg.defects[0].size = Some(0.5);
        cfg.load.torque_n_m = 20.0;
        cfg.load.amplitude_n_m = 5.0;
        cfg.load.frequency_hz = 30.0;
        let (mut skipped, mut wide) = (0, 0);
        for cfg in [cfg, crate::presets::rig()] {
            let model = Model::new(&cfg).expect("valid").0;
            let (mut classes, _, _) = tooth_classes(&model);
            for ci in 0..model.chains.len() {
                let (mut sys, _) = chain_system(&model, ci, &mut classes);
                let lay = chain_layout(&model, ci, &mut classes);
                let (acc, _) = chain_accelerations(&model, ci, &lay, &classes);
                let a = chain_matrix(&model, ci, &lay, &classes, &acc);
                #[cfg(target_arch = "x86_64")]
                let copies = [false, std::arch::is_x86_feature_detected!("avx")];
                #[cfg(not(target_arch = "x86_64"))]
                let copies = [false];
                for (level, avx) in (0..LEVELS).flat_map(|l| copies.map(|c| (l, c))) {
                    sys.use_avx(avx);
                    let e = (&a * (model.dt_s() / (1u64 << level) as f64)).exp();
                    let x: Vec<f64> = (0..sys.dim)
                        .map(|i| match i % 5 {
                            0 => 0.0,
                            1 => -0.0,
                            _ => (i as f64 * 1.3).sin() * 10f64.powi(i as i32 % 7 - 3),
                        })
                        .collect();
                    sys.x[..sys.dim].copy_from_slice(&x);
                    sys.drift(level);
                    for i in 0..sys.dim {
                        let dense = (0..sys.dim).fold(0.0, |sum, j| sum + e[(i, j)] * x[j]);
                        assert_eq!(
                            sys.x[i].to_bits(),
                            dense.to_bits(),
                            "chain {ci} level {level} avx {avx} row {i}: {} vs {dense}",
                            sys.x[i]
                        );
                    }
                    assert!(sys.x[sys.dim..].iter().all(|&v| v == 0.0), "padding stays zero");
                    skipped += sys.dim.saturating_sub(sys.dense_rows(level));
                    wide += usize::from(sys.dense_rows(level) >= AVX_ROW_MID);
                }
            }
        }
        assert!(skipped > 0, "no sparse row was skipped");
        assert!(wide > 0, "no chain has the AVX copy's blocks of 24 rows or more");
    }
}
