//! The typed feature configuration: which signals, spectrum and TSA parameters, sensor
//! realism. A serde struct that rejects unknown keys, with documented defaults and a
//! [`FeatureSettings::validate`] whose errors name the field, the value and the allowed range.

use serde::{Deserialize, Serialize};

use super::FeatureError;
use super::spectrum::WindowKind;
use crate::signals::glob_match;

/// A frequency band whose power becomes the feature `band_<name>`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Band {
    /// Name used in the feature name: lower-case letters, digits and `_`.
    pub name: String,
    /// Lower edge, inclusive \[Hz\].
    pub lo_hz: f64,
    /// Upper edge, exclusive \[Hz\]; a band reaching above the Nyquist frequency is cut there.
    pub hi_hz: f64,
}

impl Band {
    fn new(name: &str, lo_hz: f64, hi_hz: f64) -> Self {
        Self { name: name.into(), lo_hz, hi_hz }
    }
}

/// Feature settings. Every field has a default ([`FeatureSettings::default`]), so a config file
/// needs only the fields it changes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FeatureSettings {
    /// Signals to featurise, as names or patterns where `*` matches any run of characters.
    /// Signals of the case that match none are skipped; features follow the case's signal
    /// order. Default: `motor_torque`, `gear*_alpha`, `mesh*_force`, `defect_tooth_accel`
    /// (angles are ramps and speeds are near-constant: poor features).
    pub signals: Vec<String>,
    /// Extra time dropped from the start of the signals passed in \[s\], on top of the solver's
    /// steady-state cut. Default 0.
    pub skip_s: f64,
    /// Longest span analysed after `skip_s` \[s\]; `None`: all that remains. Default `None`.
    /// Fixing it makes spectra of cases with different run lengths comparable bin for bin.
    pub duration_s: Option<f64>,
    /// Spectrum window. Default `hann`.
    pub window: WindowKind,
    /// Welch segment length \[samples\]; `None`: one full-length periodogram (cut to the largest
    /// 2^a 3^b 5^c length, c <= 2, that fits). Default `None`: the finest resolution, needed to resolve
    /// sidebands one shaft frequency from the mesh harmonic. Allowed 16 to 2^24.
    pub welch_segment: Option<usize>,
    /// Overlap of Welch segments \[fraction\]. Default 0.5, allowed 0 to 0.95.
    pub welch_overlap: f64,
    /// Number of spectral peaks K reported (`peak1_hz`, `peak1_amp`, ...). Default 5, allowed
    /// 1 to 64.
    pub peaks: usize,
    /// Minimum distance between reported peaks \[Hz\] (never less than 3 bins). Default 5 Hz,
    /// allowed 0 to 1e6.
    pub peak_min_separation_hz: f64,
    /// Bands whose power is reported. Default `0_1khz` 0-1 kHz, `1_5khz` 1-5 kHz, `5_20khz`
    /// 5-20 kHz. At most 64, names unique.
    pub bands: Vec<Band>,
    /// Mesh harmonics H read from the spectrum and used by FM0 and the TSA decomposition.
    /// Default 3, allowed 1 to 10.
    pub mesh_harmonics: u32,
    /// Search half-width around each expected mesh or sideband frequency [fraction of that
    /// frequency]; absorbs the speed drift of a loaded train. Default 0.005, allowed 0 to 0.05.
    pub mesh_tolerance: f64,
    /// Revolutions averaged by the TSA; `None`: every complete revolution. Default `None`.
    /// With `Some(n)`, a case with fewer than n revolutions gets NaN condition indicators.
    /// Allowed 1 to 100000.
    pub tsa_revolutions: Option<u32>,
    /// TSA points per revolution; `None`: the power of two at or above the samples per
    /// revolution. Default `None`. Allowed 16 to 2^20.
    pub tsa_samples_per_rev: Option<u32>,
    /// Shaft orders 1..=S counted as regular (removed from the difference and residual
    /// signals). Default 2 (shaft frequency and its second harmonic, as in Zakrajsek et al.).
    /// Allowed 0 to 20.
    pub tsa_shaft_orders: u32,
    /// Sideband orders either side of each mesh harmonic counted as regular (removed from the
    /// difference signal only). Default 1 (first-order sidebands, Lebold et al.). Allowed 0 to 10.
    pub tsa_sidebands: u32,
    /// Mesh harmonics counted as regular in the TSA decomposition (removed from the
    /// difference and residual signals); `None`: every harmonic the TSA resolves (Zakrajsek et
    /// al.: "the primary meshing frequency and harmonics"). Default `None`, allowed 1 to 1000.
    /// FM0 and the spectral mesh features use `mesh_harmonics`.
    pub tsa_regular_harmonics: Option<u32>,
    /// Angle reference of the TSA. Default `auto`.
    pub tsa_reference: TsaReference,
    /// Where each tooth's segment of the TSA starts, past the angle at which the tooth enters
    /// the zone of contact \[tooth pitches\]: tooth t's segment is `[t + offset, t + 1 +
    /// offset)` pitches of the gear's angle. Default 0.5: a spur tooth with a contact ratio
    /// near 1.6 shares the load with the tooth before it for its first half pitch or so (and
    /// the `rig`'s entry relief, 0.6 pitch long, unloads it there), so its own effect starts
    /// about half a pitch in. Allowed -1 to 1.
    pub tooth_offset_pitches: f64,
    /// Mesh harmonic demodulated (`<gear>_<mesh>_am_kurtosis`, ...): the band of orders
    /// `h z +- floor((z - 1) / 2)` of the gear's TSA. Default 1 (the mesh frequency), allowed 1
    /// to 10.
    pub demod_harmonic: u32,
}

/// Where the TSA takes each gear's angle from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum TsaReference {
    /// `tacho` when the model has a tachometer (`[[tachos]]`), `angle` when it has none.
    #[default]
    Auto,
    /// The angle a vibration analyst rebuilds from the tachometer pulses
    /// (`sensor::angle_from_pulses`): a gear's own tachometer, or the first tachometer's
    /// angle times the nominal gear ratio for a gear without one. An error on a model
    /// without a tachometer.
    Tacho,
    /// The simulated hub angle: an ideal encoder on every shaft.
    Angle,
}

/// The default feature signals: what a test rig measures (housing accelerometers, the motor's
/// torque and speed, the transmission error its encoders count). The model's internal signals
/// (`gear*_alpha`, `mesh*_force`, `mesh*_te`, `defect_tooth_*`) are there by name, never by
/// default: no sensor sees them.
pub const DEFAULT_SIGNALS: [&str; 4] =
    ["housing_accel_*", "motor_torque", "motor_omega", "encoder_te_*"];

impl Default for FeatureSettings {
    fn default() -> Self {
        Self {
            signals: DEFAULT_SIGNALS.map(String::from).to_vec(),
            skip_s: 0.0,
            duration_s: None,
            window: WindowKind::Hann,
            welch_segment: None,
            welch_overlap: 0.5,
            peaks: 5,
            peak_min_separation_hz: 5.0,
            bands: vec![
                Band::new("0_1khz", 0.0, 1000.0),
                Band::new("1_5khz", 1000.0, 5000.0),
                Band::new("5_20khz", 5000.0, 20000.0),
            ],
            mesh_harmonics: 3,
            mesh_tolerance: 0.005,
            tsa_revolutions: None,
            tsa_samples_per_rev: None,
            tsa_shaft_orders: 2,
            tsa_sidebands: 1,
            tsa_regular_harmonics: None,
            tsa_reference: TsaReference::Auto,
            tooth_offset_pitches: 0.5,
            demod_harmonic: 1,
        }
    }
}

/// `Ok` when `v` is finite and in `\[lo, hi\]`, else the range error for `field`.
fn check(field: &str, v: f64, lo: f64, hi: f64) -> Result<(), FeatureError> {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(())
    } else {
        Err(FeatureError::range(field, v, format!("a finite number in [{lo}, {hi}]")))
    }
}

/// Feature keys of earlier versions that belong to the sensor chain now, with what to write.
pub const MOVED_TO_SENSOR: [(&str, &str); 3] = [
    (
        "noise_snr_db",
        "`noise_snr_db` moved from the feature settings to the sensor chain: `[sensor] noise_snr_db = ...`, which the stored waveforms see too",
    ),
    (
        "resample_hz",
        "`resample_hz` moved from the feature settings to the sensor chain: `[sensor] rate_hz = ...` (anti-aliased), which the stored waveforms see too",
    ),
    (
        "tacho_pulses_per_rev",
        "`tacho_pulses_per_rev` is gone: a tachometer and its pulses per revolution are part of the model (`[[tachos]] gear, pulses_per_rev`)",
    ),
];

fn check_int(field: &str, v: u64, lo: u64, hi: u64) -> Result<(), FeatureError> {
    if (lo..=hi).contains(&v) {
        Ok(())
    } else {
        Err(FeatureError::range(field, v, format!("an integer in [{lo}, {hi}]")))
    }
}

fn is_ident(s: &str, extra: char) -> bool {
    !s.is_empty()
        && s.chars().all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_' || c == extra)
}

impl FeatureSettings {
    /// Parses TOML (unknown keys rejected) and validates.
    pub fn from_toml_str(text: &str) -> Result<Self, FeatureError> {
        if let Ok(t) = text.parse::<toml::Table>()
            && let Some(msg) = MOVED_TO_SENSOR.iter().find(|(k, _)| t.contains_key(*k)).map(|m| m.1)
        {
            return Err(FeatureError::Parse(msg.to_string()));
        }
        let s: Self = toml::from_str(text).map_err(|e| FeatureError::Parse(e.to_string()))?;
        s.validate()?;
        Ok(s)
    }

    /// Checks every field against its allowed range; the error names the first bad field
    /// (dotted path, e.g. `bands.1.hi_hz`), its value and what is allowed.
    pub fn validate(&self) -> Result<(), FeatureError> {
        if self.signals.is_empty() {
            return Err(FeatureError::range(
                "signals",
                "[]",
                "at least one signal name or pattern",
            ));
        }
        for (i, s) in self.signals.iter().enumerate() {
            if !s.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '*') || s.is_empty()
            {
                return Err(FeatureError::range(
                    format!("signals.{i}"),
                    format!("{s:?}"),
                    "a non-empty name of letters, digits, `_` and `*`",
                ));
            }
        }
        check("skip_s", self.skip_s, 0.0, 1e6)?;
        if let Some(d) = self.duration_s {
            check("duration_s", d, 1e-6, 1e6)?;
        }
        if let Some(l) = self.welch_segment {
            check_int("welch_segment", l as u64, 16, 1 << 24)?;
        }
        check("welch_overlap", self.welch_overlap, 0.0, 0.95)?;
        check_int("peaks", self.peaks as u64, 1, 64)?;
        check("peak_min_separation_hz", self.peak_min_separation_hz, 0.0, 1e6)?;
        if self.bands.len() > 64 {
            return Err(FeatureError::range("bands", self.bands.len(), "at most 64 bands"));
        }
        for (i, b) in self.bands.iter().enumerate() {
            if !is_ident(&b.name, '_') {
                return Err(FeatureError::range(
                    format!("bands.{i}.name"),
                    format!("{:?}", b.name),
                    "a non-empty name of lower-case letters, digits and `_`",
                ));
            }
            if self.bands[..i].iter().any(|o| o.name == b.name) {
                return Err(FeatureError::range(
                    format!("bands.{i}.name"),
                    format!("{:?}", b.name),
                    "a name not used by an earlier band",
                ));
            }
            check(&format!("bands.{i}.lo_hz"), b.lo_hz, 0.0, 1e9)?;
            if !(b.hi_hz.is_finite() && b.hi_hz > b.lo_hz && b.hi_hz <= 1e9) {
                return Err(FeatureError::range(
                    format!("bands.{i}.hi_hz"),
                    b.hi_hz,
                    format!("a finite number in ({}, 1e9]", b.lo_hz),
                ));
            }
        }
        check_int("mesh_harmonics", self.mesh_harmonics.into(), 1, 10)?;
        check("mesh_tolerance", self.mesh_tolerance, 0.0, 0.05)?;
        if let Some(r) = self.tsa_revolutions {
            check_int("tsa_revolutions", r.into(), 1, 100_000)?;
        }
        if let Some(m) = self.tsa_samples_per_rev {
            check_int("tsa_samples_per_rev", m.into(), 16, 1 << 20)?;
        }
        check_int("tsa_shaft_orders", self.tsa_shaft_orders.into(), 0, 20)?;
        check_int("tsa_sidebands", self.tsa_sidebands.into(), 0, 10)?;
        if let Some(h) = self.tsa_regular_harmonics {
            check_int("tsa_regular_harmonics", h.into(), 1, 1000)?;
        }
        check("tooth_offset_pitches", self.tooth_offset_pitches, -1.0, 1.0)?;
        check_int("demod_harmonic", self.demod_harmonic.into(), 1, 10)?;
        Ok(())
    }

    /// Whether signal `name` is featurised (matches one of [`Self::signals`]).
    pub fn selects(&self, name: &str) -> bool {
        self.signals.iter().any(|p| glob_match(p, name))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn features_settings_default_is_valid_and_round_trips() {
        let s = FeatureSettings::default();
        s.validate().unwrap();
        let text = toml::to_string(&s).unwrap();
        assert_eq!(FeatureSettings::from_toml_str(&text).unwrap(), s);
        // A partial file keeps the other defaults.
        let p = FeatureSettings::from_toml_str("peaks = 3\nskip_s = 0.5\n").unwrap();
        assert_eq!(p.peaks, 3);
        assert_eq!(p.bands, s.bands);
    }

    #[test]
    fn features_settings_errors_name_field_value_and_range() {
        let e = FeatureSettings::from_toml_str("peaks = 0").unwrap_err();
        assert_eq!(e.to_string(), "`peaks` = 0: an integer in [1, 64]");
        let e = FeatureSettings::from_toml_str("welch_overlap = 0.99").unwrap_err();
        assert_eq!(e.to_string(), "`welch_overlap` = 0.99: a finite number in [0, 0.95]");
        let mut s = FeatureSettings::default();
        s.bands[1].hi_hz = 500.0;
        assert_eq!(
            s.validate().unwrap_err().to_string(),
            "`bands.1.hi_hz` = 500: a finite number in (1000, 1e9]"
        );
        s = FeatureSettings::default();
        s.bands[2].name = "0_1khz".into();
        assert!(s.validate().unwrap_err().to_string().starts_with("`bands.2.name`"));
        assert!(matches!(FeatureSettings::from_toml_str("peeks = 3"), Err(FeatureError::Parse(_))));
        s = FeatureSettings { skip_s: f64::NAN, ..Default::default() };
        assert!(s.validate().unwrap_err().to_string().starts_with("`skip_s` = NaN"));
        let e = FeatureSettings::from_toml_str("noise_snr_db = 30").unwrap_err();
        assert!(e.to_string().contains("[sensor] noise_snr_db"), "{e}");
    }

    #[test]
    fn features_settings_select() {
        // The defaults are what a rig measures; the model's internal states are there by name.
        let s = FeatureSettings::default();
        assert!(s.selects("housing_accel_top") && s.selects("motor_torque"));
        assert!(s.selects("encoder_te_gear1_gear2") && !s.selects("encoder_gear1"));
        assert!(
            !s.selects("defect_tooth_accel") && !s.selects("gear1_alpha") && !s.selects("mesh1_te")
        );
    }
}
