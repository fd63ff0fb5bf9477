//! The output signals of a model: names, units and where each value comes from. The model owns
//! this list; integrators only answer the questions in [`crate::solver::StateView`], and one
//! generic writer ([`crate::solver::write_sample`]) turns the answers into a row in this order.

use super::{Encoder, EncoderTe, Gear, Mesh, Rotor};

/// What a signal measures, in terms an integrator can answer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Source {
    /// Motor torque M \[N m\].
    MotorTorque,
    /// Motor speed \[rad/s\].
    MotorOmega,
    /// Hub angle of a gear \[rad\].
    GearAngle(usize),
    /// Hub speed of a gear \[rad/s\].
    GearOmega(usize),
    /// Hub angular acceleration of a gear \[rad/s^2\].
    GearAlpha(usize),
    /// Speed of a rotor without teeth \[rad/s\].
    RotorOmega(usize),
    /// Sum of a mesh's contact forces \[N\], drive flank positive.
    MeshForce(usize),
    /// Transmission error of a mesh `R_a phi_a - R_b phi_b` \[m\].
    MeshTe(usize),
    /// Deflection `q - R phi` of tooth `tooth` (0-based) of gear `gear` \[m\].
    ToothDeflection {
        /// Gear index.
        gear: usize,
        /// Tooth index, 0-based.
        tooth: usize,
    },
    /// Absolute acceleration `q''` of a tooth \[m/s^2\].
    ToothAccel {
        /// Gear index.
        gear: usize,
        /// Tooth index, 0-based.
        tooth: usize,
    },
    /// Acceleration of a housing accelerometer \[m/s^2\] (index into the housing's sensors);
    /// filled by the run loop, which owns the housing's state.
    HousingAccel(usize),
    /// A tachometer's pulse signal \[V\]: 5 V during the first half of each of its pulses'
    /// angular periods, 0 V during the second.
    Tacho {
        /// Gear index.
        gear: usize,
        /// Pulses per revolution.
        pulses: u32,
    },
    /// The angle a rotary encoder counts \[rad\] (index into the model's encoders).
    Encoder(usize),
    /// The transmission error two encoders measure \[m\] (index into the model's encoder
    /// pairs, [`super::EncoderTe`]).
    EncoderTe(usize),
}

impl Source {
    /// Whether a test rig can measure it (an accelerometer on the housing, a tachometer, the
    /// motor's torque or speed, a brake's speed): the default feature signals. The others are
    /// internal states of the model (tooth bodies, hub angles and accelerations, mesh forces
    /// and transmission error) that no sensor sees.
    pub fn measurable(&self) -> bool {
        matches!(
            self,
            Source::HousingAccel(_)
                | Source::Tacho { .. }
                | Source::Encoder(_)
                | Source::EncoderTe(_)
                | Source::MotorTorque
                | Source::MotorOmega
        )
    }

    /// Whether a data-acquisition system reads it as a digital input (a counter or a TTL
    /// level, latched at each sample instant) rather than an analog channel: no anti-alias
    /// filter, noise or ADC.
    pub fn digital(&self) -> bool {
        matches!(self, Source::Tacho { .. } | Source::Encoder(_) | Source::EncoderTe(_))
    }
}

/// Name, unit and source of an output signal.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SignalSpec {
    /// Name (`gear1_alpha`).
    pub name: String,
    /// Unit (`rad/s^2`).
    pub unit: &'static str,
    /// Where its value comes from.
    pub source: Source,
}

/// Name of mesh `index` in signal and feature names (`mesh1`, `mesh2`, ...).
pub fn mesh_name(index: usize) -> String {
    format!("mesh{}", index + 1)
}

/// A family of signals: name suffix, unit, and the source for an index.
type Family = (&'static str, &'static str, fn(usize) -> Source);

/// What the signal list is made from.
pub struct Parts<'a> {
    /// Gears.
    pub gears: &'a [Gear],
    /// Rotors without teeth.
    pub rotors: &'a [Rotor],
    /// Meshes.
    pub meshes: &'a [Mesh],
    /// The watched tooth `(gear, tooth)`.
    pub watched: (usize, usize),
    /// The housing, if any.
    pub housing: Option<&'a crate::housing::Housing>,
    /// Tachometers `(gear, pulses per revolution)`.
    pub tachos: &'a [(usize, u32)],
    /// Rotary encoders.
    pub encoders: &'a [Encoder],
    /// The encoder pairs' transmission errors.
    pub encoder_tes: &'a [EncoderTe],
}

/// The signal list of a model, in output order.
pub fn signal_list(parts: &Parts) -> Vec<SignalSpec> {
    let Parts { gears, rotors, meshes, watched, housing, tachos, encoders, encoder_tes } = *parts;
    let sig = |name: String, unit, source| SignalSpec { name, unit, source };
    let mut s = vec![
        sig("motor_torque".into(), "N m", Source::MotorTorque),
        sig("motor_omega".into(), "rad/s", Source::MotorOmega),
    ];
    let per_gear: [Family; 3] = [
        ("phi", "rad", Source::GearAngle),
        ("omega", "rad/s", Source::GearOmega),
        ("alpha", "rad/s^2", Source::GearAlpha),
    ];
    for (suffix, unit, source) in per_gear {
        s.extend(
            gears
                .iter()
                .enumerate()
                .map(|(g, gear)| sig(format!("{}_{suffix}", gear.name), unit, source(g))),
        );
    }
    s.extend(
        rotors
            .iter()
            .enumerate()
            .map(|(r, rotor)| sig(format!("{}_omega", rotor.name), "rad/s", Source::RotorOmega(r))),
    );
    let per_mesh: [Family; 2] = [("force", "N", Source::MeshForce), ("te", "m", Source::MeshTe)];
    for (suffix, unit, source) in per_mesh {
        s.extend(
            (0..meshes.len()).map(|m| sig(format!("{}_{suffix}", mesh_name(m)), unit, source(m))),
        );
    }
    let (gear, tooth) = watched;
    s.push(sig("defect_tooth_q".into(), "m", Source::ToothDeflection { gear, tooth }));
    s.push(sig("defect_tooth_accel".into(), "m/s^2", Source::ToothAccel { gear, tooth }));
    if let Some(h) = housing {
        s.extend(h.sensors.iter().enumerate().map(|(i, name)| {
            sig(format!("housing_accel_{name}"), "m/s^2", Source::HousingAccel(i))
        }));
    }
    s.extend(tachos.iter().map(|&(gear, pulses)| {
        sig(format!("tacho_{}", gears[gear].name), "V", Source::Tacho { gear, pulses })
    }));
    let encoder_gear = |e: usize| &gears[encoders[e].gear].name;
    s.extend(
        (0..encoders.len())
            .map(|e| sig(format!("encoder_{}", encoder_gear(e)), "rad", Source::Encoder(e))),
    );
    s.extend(encoder_tes.iter().enumerate().map(|(k, te)| {
        let name = format!("encoder_te_{}_{}", encoder_gear(te.a), encoder_gear(te.b));
        sig(name, "m", Source::EncoderTe(k))
    }));
    s
}
