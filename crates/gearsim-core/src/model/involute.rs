//! The involute geometry of a pair of gears: each gear's base pitch (the pair counter's unit)
//! and, for two gears whose base pitches agree, their path of contact along the line of action
//! (what the meshes' contact constants and the fault kinds' flank positions are measured on).

/// Base pitch `2 pi R / z` of a gear \[m\].
pub fn base_pitch_m(base_radius_m: f64, teeth: u32) -> f64 {
    2.0 * std::f64::consts::PI * base_radius_m / f64::from(teeth)
}

/// The involute path of contact of two gears with equal base pitch, measured along the line
/// of action from the driving gear's base tangent point T_a.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathOfContact {
    /// Distance T_a to the start of contact A (where the driven gear's tip circle cuts the
    /// line of action) \[m\].
    pub start_m: f64,
    /// Distance T_a to T_b, `a sin(alpha)` \[m\].
    pub tangents_m: f64,
    /// Position of the pitch point from A \[base pitches\].
    pub pitch_point_pitches: f64,
    /// Length A to E over the base pitch: the contact ratio \[-\].
    pub contact_ratio: f64,
}

impl PathOfContact {
    /// The geometry of standard gears (pitch radius `r_b / cos(alpha)`, tip radius
    /// `r_p + h_a* m`, module `2 r_p / z`) at the standard centre distance `r_pa + r_pb`.
    pub fn involute(
        (ra, za): (f64, u32),
        (rb, zb): (f64, u32),
        pressure_angle_deg: f64,
        addendum_factor: f64,
    ) -> Self {
        let alpha = pressure_angle_deg.to_radians();
        let (rpa, rpb) = (ra / alpha.cos(), rb / alpha.cos());
        let (ma, mb) = (2.0 * rpa / f64::from(za), 2.0 * rpb / f64::from(zb));
        let (rta, rtb) = (rpa + addendum_factor * ma, rpb + addendum_factor * mb);
        let tangents_m = (rpa + rpb) * alpha.sin();
        let start_m = tangents_m - (rtb * rtb - rb * rb).sqrt();
        let end_m = (rta * rta - ra * ra).sqrt();
        let pitch = base_pitch_m(ra, za);
        Self {
            start_m,
            tangents_m,
            pitch_point_pitches: (ra * alpha.tan() - start_m) / pitch,
            contact_ratio: (end_m - start_m) / pitch,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A textbook pair (z 30/20, module 4.5 mm, 20 deg, h_a* = 1): contact ratio from the
    /// closed form `(sqrt(ra_t^2 - ra_b^2) + sqrt(rb_t^2 - rb_b^2) - a sin(alpha)) / p_b`.
    #[test]
    fn involute_path_of_contact_matches_the_textbook_contact_ratio() {
        let alpha = 20f64.to_radians();
        let m = 4.5e-3;
        let (rpa, rpb) = (m * 30.0 / 2.0, m * 20.0 / 2.0);
        let (ra, rb) = (rpa * alpha.cos(), rpb * alpha.cos());
        let p = PathOfContact::involute((ra, 30), (rb, 20), 20.0, 1.0);
        let (rta, rtb) = (rpa + m, rpb + m);
        let pb = std::f64::consts::PI * m * alpha.cos();
        let eps = ((rta * rta - ra * ra).sqrt() + (rtb * rtb - rb * rb).sqrt()
            - (rpa + rpb) * alpha.sin())
            / pb;
        assert!((p.contact_ratio - eps).abs() < 1e-12, "{} vs {eps}", p.contact_ratio);
        assert!((p.contact_ratio - 1.605).abs() < 1e-3, "{}", p.contact_ratio);
        // The pitch point lies inside the path, nearer its middle than its ends.
        assert!(p.pitch_point_pitches > 0.5 && p.pitch_point_pitches < p.contact_ratio - 0.5);
        // At the pitch point the lever arms are in the ratio of the base radii (pure rolling).
        let rho_a = p.start_m + p.pitch_point_pitches * pb;
        assert!((rho_a / (p.tangents_m - rho_a) - ra / rb).abs() < 1e-12);
    }
}
