//! Annex A of the paper: a tooth's bending stiffness from its involute geometry.
//!
//! The tooth is one Euler-Bernoulli beam element (Hermite cubic shape functions, DOFs
//! `\[q1, theta1, q2, theta2\]`) from the root circle (node 1, clamped) to the load point
//! (node 2). Its half-thickness `y` along the height is interpolated quadratically through
//! three points (root, middle, load point) with the Annex's `P1 = 2z^2 - 3z + 1`,
//! `P2 = 4z(1 - z)`, `P3 = z(2z - 1)`; the element stiffness
//! `k_ij = int_0^1 E I(z) N_i'' N_j'' / L^3 dz` is condensed to the load point,
//! `k_tooth = k33 - k34 k44^-1 k43`.
//!
//! Second moment of area: the Annex prints `y^2 A`; for a rectangular section of thickness `2y`
//! and face width `b` the beam's is `I = b (2y)^3 / 12 = y^2 A / 3`, which is what we use (the
//! printed form would make the tooth three times stiffer). Bending only: shear and root
//! (foundation) flexibility and the contact's own compliance are not in the Annex's model, so
//! this stiffness is an upper bound of the real tooth's.
//!
//! Damaged teeth (the `crack` and `broken` fault kinds, `model::faults`): the same beam with a
//! cracked section ([`cracked_beam_stiffness`]) or cut short below its load point
//! ([`tooth_stiffness_with`]).

use serde::{Deserialize, Serialize};

use crate::error::ConfigError;

/// Where the tooth is loaded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum LoadPoint {
    /// At the pitch circle (the mesh's mean contact point; default).
    #[default]
    Pitch,
    /// At the tip circle (the stiffness of a tooth loaded at its tip).
    Tip,
}

/// Involute spur tooth geometry.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ToothGeometry {
    /// Module m \[m\] (pitch diameter / teeth).
    pub module_m: f64,
    /// Pressure angle \[deg\].
    pub pressure_angle_deg: f64,
    /// Addendum factor h_a* \[-\] (1.0 standard): tip radius `r + h_a* m`.
    pub addendum_factor: f64,
    /// Dedendum factor h_f* \[-\] (1.25 standard): root radius `r - h_f* m`.
    pub dedendum_factor: f64,
    /// Face width b \[m\].
    pub face_width_m: f64,
    /// Young's modulus of the tooth E \[Pa\].
    pub youngs_modulus_pa: f64,
    /// Load point.
    #[serde(default)]
    pub load_at: LoadPoint,
}

impl ToothGeometry {
    /// A standard 20 degree full-depth tooth (h_a* = 1, h_f* = 1.25), steel.
    pub fn standard(module_m: f64, face_width_m: f64) -> Self {
        Self {
            module_m,
            pressure_angle_deg: 20.0,
            addendum_factor: 1.0,
            dedendum_factor: 1.25,
            face_width_m,
            youngs_modulus_pa: 210e9,
            load_at: LoadPoint::Pitch,
        }
    }

    /// Range checks; `field` is the dotted path of this table.
    pub fn validate(&self, field: &str, teeth: u32) -> Result<(), ConfigError> {
        let pos = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(ConfigError::range(format!("{field}.{name}"), v, "must be a finite number > 0"))
            }
        };
        pos("module_m", self.module_m)?;
        pos("face_width_m", self.face_width_m)?;
        pos("youngs_modulus_pa", self.youngs_modulus_pa)?;
        pos("addendum_factor", self.addendum_factor)?;
        pos("dedendum_factor", self.dedendum_factor)?;
        if !(self.pressure_angle_deg > 0.0 && self.pressure_angle_deg <= 35.0) {
            return Err(ConfigError::range(
                format!("{field}.pressure_angle_deg"),
                self.pressure_angle_deg,
                "must be in (0, 35]",
            ));
        }
        let z = teeth as f64;
        if self.dedendum_factor >= z / 2.0 {
            return Err(ConfigError::range(
                format!("{field}.dedendum_factor"),
                self.dedendum_factor,
                format!(
                    "must be below teeth / 2 = {} (the root circle must have a positive radius)",
                    z / 2.0
                ),
            ));
        }
        if half_thickness(self, teeth, self.tip_radius(teeth)) <= 0.0 {
            return Err(ConfigError::range(
                format!("{field}.addendum_factor"),
                self.addendum_factor,
                "the tooth comes to a point below its tip circle (pointed tooth): lower it",
            ));
        }
        Ok(())
    }

    fn pitch_radius(&self, teeth: u32) -> f64 {
        self.module_m * teeth as f64 / 2.0
    }

    fn tip_radius(&self, teeth: u32) -> f64 {
        self.pitch_radius(teeth) + self.addendum_factor * self.module_m
    }

    fn root_radius(&self, teeth: u32) -> f64 {
        self.pitch_radius(teeth) - self.dedendum_factor * self.module_m
    }
}

fn involute(alpha: f64) -> f64 {
    alpha.tan() - alpha
}

/// Half chordal thickness of the tooth at radius `r` \[m\]. Below the base circle the flank is
/// taken radial (the thickness angle of the base circle is kept): no trochoidal fillet.
pub fn half_thickness(g: &ToothGeometry, teeth: u32, r: f64) -> f64 {
    let alpha = g.pressure_angle_deg.to_radians();
    let rp = g.pitch_radius(teeth);
    let rb = rp * alpha.cos();
    let r_eff = r.max(rb);
    let alpha_x = (rb / r_eff).acos();
    let psi = std::f64::consts::PI / (2.0 * teeth as f64) + involute(alpha) - involute(alpha_x);
    r * psi.sin()
}

/// Condensed bending stiffness \[N/m\] of a beam of length `len_m`, modulus `e`, face width `b`,
/// with half-thickness `y(z) = P1 y1 + P2 y2 + P3 y3` along `z = x / len_m`.
pub fn beam_stiffness(len_m: f64, e: f64, b: f64, y: [f64; 3]) -> f64 {
    cracked_beam_stiffness(len_m, e, b, y, f64::INFINITY)
}

/// [`beam_stiffness`] of the beam with a root crack whose tip line runs parallel to the
/// centre line at `crack_line_m` from it on the cracked side (`h_q` of the straight-line
/// cracked-section model; `f64::INFINITY`: no crack). A section whose flank lies beyond the
/// line keeps only the material between the line and the other flank, thickness `y + h_q`;
/// the others are whole, `2 y`: thickness `y + min(y, h_q)` (Wu, Zuo and Parey 2008; Chaari,
/// Fakhfakh and Haddar 2009). The integral is cut where `y = h_q`, so that each piece's
/// integrand is a polynomial the Gauss rule integrates exactly.
pub fn cracked_beam_stiffness(len_m: f64, e: f64, b: f64, y: [f64; 3], crack_line_m: f64) -> f64 {
    // 8-point Gauss-Legendre on [0, 1]: exact for the degree-8 integrand (y^3 times N''N'').
    const X: [f64; 4] = [
        0.183_434_642_495_649_8,
        0.525_532_409_916_329,
        0.796_666_477_413_626_7,
        0.960_289_856_497_536_3,
    ];
    const W: [f64; 4] = [
        0.362_683_783_378_362,
        0.313_706_645_877_887_3,
        0.222_381_034_453_374_5,
        0.101_228_536_290_376_3,
    ];
    // y(z) = a z^2 + b z + c; the crack line cuts it where y = h_q.
    let (qa, qb, qc) = (2.0 * y[0] - 4.0 * y[1] + 2.0 * y[2], 4.0 * y[1] - 3.0 * y[0] - y[2], y[0]);
    let mut cuts = [0.0, 1.0, 1.0, 1.0];
    let mut n = 1;
    for r in quadratic_roots(qa, qb, qc - crack_line_m) {
        if r > 0.0 && r < 1.0 {
            cuts[n] = r;
            n += 1;
        }
    }
    cuts[1..n].sort_by(f64::total_cmp);
    let (mut k33, mut k34, mut k44) = (0.0, 0.0, 0.0);
    for piece in cuts[..=n].windows(2) {
        let (z0, span) = (piece[0], piece[1] - piece[0]);
        for (x, w) in X.iter().zip(&W) {
            for s in [-1.0, 1.0] {
                let z = z0 + span * (0.5 * (1.0 + s * x));
                let wz = span * (0.5 * w);
                let (p1, p2, p3) =
                    (2.0 * z * z - 3.0 * z + 1.0, 4.0 * z * (1.0 - z), z * (2.0 * z - 1.0));
                let yz = p1 * y[0] + p2 * y[1] + p3 * y[2];
                let ei = e * b * (yz + yz.min(crack_line_m)).powi(3) / 12.0;
                let (n3, n4) = (6.0 - 12.0 * z, len_m * (-2.0 + 6.0 * z));
                let c = wz * ei / len_m.powi(3);
                k33 += c * n3 * n3;
                k34 += c * n3 * n4;
                k44 += c * n4 * n4;
            }
        }
    }
    k33 - k34 * k34 / k44
}

/// Real roots of `a z^2 + b z + c` (none, one or two; NaN marks an unused slot).
fn quadratic_roots(a: f64, b: f64, c: f64) -> [f64; 2] {
    if a.abs() <= 1e-12 * (b.abs() + c.abs()) {
        return if b != 0.0 { [-c / b, f64::NAN] } else { [f64::NAN; 2] };
    }
    let disc = b * b - 4.0 * a * c;
    if disc < 0.0 {
        return [f64::NAN; 2];
    }
    // The stable pair: q = -(b + sign(b) sqrt(disc)) / 2, roots q / a and c / q.
    let q = -0.5 * (b + disc.sqrt().copysign(b));
    [q / a, if q != 0.0 { c / q } else { f64::NAN }]
}

/// Radius of the root circle \[m\] (the beam's clamped end).
pub fn root_radius(g: &ToothGeometry, teeth: u32) -> f64 {
    g.root_radius(teeth)
}

/// Radius of the tip circle \[m\].
pub fn tip_radius(g: &ToothGeometry, teeth: u32) -> f64 {
    g.tip_radius(teeth)
}

/// Half-thickness h_c \[m\] of the beam's widest section, where a root crack starts: the
/// largest of the interpolated `y` (near the base circle, the foot of the involute, with the
/// radial flank below it).
pub fn crack_start_half_thickness(g: &ToothGeometry, teeth: u32) -> f64 {
    let (_, y) = beam_sections(g, teeth, f64::INFINITY);
    let (a, b) = (2.0 * y[0] - 4.0 * y[1] + 2.0 * y[2], 4.0 * y[1] - 3.0 * y[0] - y[2]);
    let vertex = if a < 0.0 { -b / (2.0 * a) } else { -1.0 };
    let at = |z: f64| a * z * z + b * z + y[0];
    let inner = if vertex > 0.0 && vertex < 1.0 { at(vertex) } else { f64::NEG_INFINITY };
    y[0].max(y[2]).max(inner)
}

/// The beam from the root circle to the load point (at most radius `left_m`): its length
/// \[m\] and half-thickness at the root, the middle and the load point \[m\].
fn beam_sections(g: &ToothGeometry, teeth: u32, left_m: f64) -> (f64, [f64; 3]) {
    let r_root = g.root_radius(teeth);
    let r_load = match g.load_at {
        LoadPoint::Pitch => g.pitch_radius(teeth),
        LoadPoint::Tip => g.tip_radius(teeth),
    }
    .min(left_m);
    let r_mid = 0.5 * (r_root + r_load);
    (r_load - r_root, [r_root, r_mid, r_load].map(|r| half_thickness(g, teeth, r)))
}

/// Bending stiffness k0 \[N/m\] of one tooth of a gear with `teeth` teeth.
pub fn tooth_stiffness(g: &ToothGeometry, teeth: u32) -> f64 {
    tooth_stiffness_with(g, teeth, f64::INFINITY, f64::INFINITY)
}

/// Bending stiffness \[N/m\] of a damaged tooth: a root crack whose tip line lies at
/// `crack_line_m` from the centre line ([`cracked_beam_stiffness`]; `f64::INFINITY`: none),
/// and only the part below radius `left_m` still there (a broken tip; `f64::INFINITY`: whole).
/// A tooth broken below its load point is loaded at what is left of its tip.
pub fn tooth_stiffness_with(g: &ToothGeometry, teeth: u32, crack_line_m: f64, left_m: f64) -> f64 {
    let (len_m, y) = beam_sections(g, teeth, left_m);
    cracked_beam_stiffness(len_m, g.youngs_modulus_pa, g.face_width_m, y, crack_line_m)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constant_section_gives_the_cantilever_closed_form() {
        let (len, e, b, y) = (9e-3, 210e9, 20e-3, 3e-3);
        let k = beam_stiffness(len, e, b, [y; 3]);
        let i = b * (2.0 * y).powi(3) / 12.0;
        let exact = 3.0 * e * i / len.powi(3);
        let err = (k - exact) / exact;
        println!("constant section: {k:.6e} N/m vs 3EI/L^3 = {exact:.6e} N/m ({err:.2e})");
        assert!(err.abs() < 5e-3);
    }

    #[test]
    fn linearly_tapered_beam_matches_an_independent_integration() {
        // Unit-load method: tip deflection of a cantilever = int_0^L x'^2 / (E I(x)) dx with x'
        // measured from the tip. The Hermite element is exact for constant EI only, so for a
        // taper it is a Ritz upper bound: stiffer than, and within a few percent of, the
        // exact compliance for a mild taper.
        let (len, e, b) = (9e-3, 210e9, 20e-3);
        let (y0, y1) = (4e-3, 2.5e-3);
        let n = 20_000;
        let mut compliance = 0.0;
        for k in 0..n {
            let z = (k as f64 + 0.5) / n as f64;
            let y = y0 + (y1 - y0) * z;
            let ei = e * b * (2.0 * y).powi(3) / 12.0;
            let arm = len * (1.0 - z);
            compliance += arm * arm / ei * len / n as f64;
        }
        let exact = 1.0 / compliance;
        let k = beam_stiffness(len, e, b, [y0, 0.5 * (y0 + y1), y1]);
        println!("taper: element {k:.5e}, exact {exact:.5e}, ratio {:.4}", k / exact);
        assert!(k >= exact * 0.999 && k < exact * 1.05);
    }

    /// A uniform beam of half-thickness `h` cracked to the line `h_q`: every section lies
    /// beyond the line, so the beam is uniform of thickness `h + h_q`, and the Hermite element
    /// is exact: `3 E I / L^3` with `I = b (h + h_q)^3 / 12`.
    #[test]
    fn cracked_uniform_beam_is_the_cantilever_of_the_reduced_section() {
        let (len, e, b, h) = (9e-3, 210e9, 20e-3, 3e-3);
        for h_q in [3e-3, 2e-3, 1e-3, 0.0] {
            let k = cracked_beam_stiffness(len, e, b, [h; 3], h_q);
            let exact = 3.0 * e * (b * (h + h_q).powi(3) / 12.0) / len.powi(3);
            assert!(((k - exact) / exact).abs() < 1e-12, "h_q {h_q}: {k} vs {exact}");
        }
        assert_eq!(
            cracked_beam_stiffness(len, e, b, [h; 3], 1.0),
            beam_stiffness(len, e, b, [h; 3])
        );
    }

    /// The same element integrals, `k_ij = int E b t^3 / 12 N_i'' N_j'' / L^3`, for a tapered
    /// beam with a crack line inside the taper (the kink where the flank meets the line lies
    /// at mid-length), by a composite Simpson rule on the thickness `t = y + min(y, h_q)`
    /// written out here; and the exact compliance by the unit-load method, of which the
    /// element is a Ritz upper bound.
    #[test]
    fn cracked_tapered_beam_matches_a_hand_integration() {
        let (len, e, b) = (9e-3, 210e9, 20e-3);
        let (y0, y1) = (4e-3, 2.5e-3);
        let h_q = 0.5 * (y0 + y1);
        let t = |z: f64| {
            let y = y0 + (y1 - y0) * z;
            if y > h_q { y + h_q } else { 2.0 * y }
        };
        let n = 20_000;
        let (mut k33, mut k34, mut k44, mut compliance) = (0.0, 0.0, 0.0, 0.0);
        for i in 0..=n {
            let z = i as f64 / n as f64;
            let w = if i == 0 || i == n {
                1.0
            } else if i % 2 == 1 {
                4.0
            } else {
                2.0
            };
            let ei = e * b * t(z).powi(3) / 12.0;
            let (n3, n4) = (6.0 - 12.0 * z, len * (6.0 * z - 2.0));
            let c = w / (3.0 * n as f64) * ei / len.powi(3);
            k33 += c * n3 * n3;
            k34 += c * n3 * n4;
            k44 += c * n4 * n4;
            compliance += w / (3.0 * n as f64) * (len * (1.0 - z)).powi(2) / ei * len;
        }
        let hand = k33 - k34 * k34 / k44;
        let k = cracked_beam_stiffness(len, e, b, [y0, 0.5 * (y0 + y1), y1], h_q);
        let exact = 1.0 / compliance;
        let sound = beam_stiffness(len, e, b, [y0, 0.5 * (y0 + y1), y1]);
        println!(
            "cracked taper: element {k:.6e}, hand {hand:.6e} ({:.1e}), exact {exact:.6e} (ratio {:.4}), sound {sound:.6e}",
            (k - hand) / hand,
            k / exact
        );
        assert!(((k - hand) / hand).abs() < 1e-6);
        assert!(k >= exact * 0.999 && k < exact * 1.05);
        assert!(k < sound);
    }

    #[test]
    fn standard_tooth_thickness_at_the_pitch_circle_is_half_the_pitch() {
        let g = ToothGeometry::standard(4e-3, 20e-3);
        let z = 30;
        let s = 2.0 * half_thickness(&g, z, g.pitch_radius(z));
        // Chordal thickness of half the circular pitch pi m / 2.
        let expected = 2.0 * g.pitch_radius(z) * (std::f64::consts::PI / (2.0 * z as f64)).sin();
        assert!((s - expected).abs() < 1e-12);
        // The tooth narrows toward the tip.
        assert!(half_thickness(&g, z, g.tip_radius(z)) < half_thickness(&g, z, g.pitch_radius(z)));
    }

    /// ISO 6336-1 single-pair stiffness c' of standard steel spur gears is about
    /// 14 N/(mm um) per mm of face width (theoretical c'_th ~ 17.5 for z = 30/20, x = 0, less the
    /// 0.8 of the basic rack and root factors). Our Annex A teeth are bending-only beams, so the
    /// pair of them in series is stiffer; this states the ratio and checks its bounds.
    #[test]
    fn mesh_equivalent_compared_with_iso_6336() {
        let (m, b) = (4e-3, 20e-3);
        let g = ToothGeometry::standard(m, b);
        let (k1, k2) = (tooth_stiffness(&g, 30), tooth_stiffness(&g, 20));
        let pair = k1 * k2 / (k1 + k2);
        // N/m -> N/um is 1e-6; per mm of face width.
        let per_width = pair * 1e-6 / (b * 1e3);
        let ratio = per_width / 14.0;
        println!(
            "Annex A: k(z30) = {k1:.3e} N/m, k(z20) = {k2:.3e} N/m, pair {pair:.3e} N/m = {per_width:.2} N/(mm um), {ratio:.2} x ISO c' = 14"
        );
        assert!(k1 > k2, "more teeth, wider root, stiffer tooth");
        assert!(ratio > 4.0 && ratio < 7.0, "ratio {ratio}");
    }
}
