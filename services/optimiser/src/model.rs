//! The quasi-static model `M(15×20) · U = R` of section III of the paper.
//!
//! ```
//! use optimiser::{RoverModel, RoverState};
//! let model = RoverModel::new(&rover_config::Rover::default(), &rover_config::Model::default());
//! let mm = model.build(&RoverState::default())?;          // flat ground, nominal pose
//! let weight: f64 = mm.r[2];                               // force_z row: ΣN·n_z = m·g
//! assert!((weight - model.weight()).abs() < 1e-12);
//! # Ok::<(), optimiser::ModelError>(())
//! ```
//!
//! The unknowns, equations and sign conventions are listed in the crate documentation. Besides
//! the matrices in physical units ([`ModelMatrices::m`], [`ModelMatrices::r`]), the builder
//! eliminates the motor torques (`M_i = R·T_i`) and parametrises the remaining 14 forces over
//! the 5-dimensional solution set, `x = x0 + Z·z` with `Z` orthonormal; the solvers work on `z`.

use crate::geometry::{V3, add, cross, cross_y, gravity_body, rot_up, scale, sub};
use nalgebra::SMatrix;
use shm_types::{WHEELS, Wheel};
use std::fmt;

/// Number of unknowns of the model (`U`).
pub const UNKNOWNS: usize = 20;
/// Number of equations of the model (rows of `M`).
pub const EQUATIONS: usize = 15;
/// Dimension of the solution set (`UNKNOWNS − EQUATIONS`).
pub const FREEDOM: usize = 5;
/// Forces kept after eliminating the motor torques: N (6), T (6), L_front, L_rear.
pub(crate) const FORCES: usize = 14;
/// Equations kept after eliminating the motor torques (whole rover 6 + passive joints 3).
pub(crate) const FORCE_EQUATIONS: usize = 9;

/// Largest accepted condition number of the row-normalised force equations (and of their normal
/// and lateral force columns); above it a state is degenerate
/// ([`ModelError::DependentEquations`], [`ModelError::UndeterminedForces`]).
pub const MAX_CONDITION: f64 = 1.0e8;

/// Column of `N_i` in `U`.
pub const fn col_n(w: Wheel) -> usize {
    w.index()
}
/// Column of `T_i` in `U`.
pub const fn col_t(w: Wheel) -> usize {
    WHEELS + w.index()
}
/// Column of `L_front` in `U`.
pub const COL_L_FRONT: usize = 2 * WHEELS;
/// Column of `L_rear` in `U`.
pub const COL_L_REAR: usize = 2 * WHEELS + 1;
/// Column of `M_i` in `U`.
pub const fn col_m(w: Wheel) -> usize {
    2 * WHEELS + 2 + w.index()
}

/// Names of the unknowns in `U` order (also the JSON `model.unknowns`).
pub const UNKNOWN_NAMES: [&str; UNKNOWNS] = [
    "N_front",
    "N_left_front",
    "N_left_rear",
    "N_right_front",
    "N_right_rear",
    "N_rear",
    "T_front",
    "T_left_front",
    "T_left_rear",
    "T_right_front",
    "T_right_rear",
    "T_rear",
    "L_front",
    "L_rear",
    "M_front",
    "M_left_front",
    "M_left_rear",
    "M_right_front",
    "M_right_rear",
    "M_rear",
];

/// Names of the equations in row order.
pub const EQUATION_NAMES: [&str; EQUATIONS] = [
    "force_x",
    "force_y",
    "force_z",
    "moment_x",
    "moment_y",
    "moment_z",
    "bogie_left",
    "bogie_right",
    "fork",
    "wheel_front",
    "wheel_left_front",
    "wheel_left_rear",
    "wheel_right_front",
    "wheel_right_rear",
    "wheel_rear",
];

/// Physical range of the contact angles (rad, ±90°).
pub const CONTACT_LIMIT: f64 = std::f64::consts::FRAC_PI_2;
/// Physical range of roll and pitch (rad, ±60°).
pub const ATTITUDE_LIMIT: f64 = std::f64::consts::FRAC_PI_3;
/// Slack allowed beyond a limit for rounding (rad).
const LIMIT_SLACK: f64 = 1e-9;
/// How far a measured bogie or fork angle may pass its mechanical stop and still count as at the
/// stop (rad, 0.5°): the stop yields a little under load and the angle sensor quantises. A front
/// wheel pressed up against its stop by an obstacle reads a hundredth of a degree beyond it.
pub const STOP_SLACK: f64 = 0.5 * std::f64::consts::PI / 180.0;

/// The state vector s of the paper (radians, all relative to the body).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RoverState {
    /// Wheel–ground contact angles in [`Wheel`] order (from straight down, positive towards the
    /// front), in [−90°, 90°].
    pub contact_angle: [f64; WHEELS],
    /// Left and right bogie angles (front wheel up positive), within ±`rover.bogie_limit_deg`.
    pub bogie: [f64; 2],
    /// Fork angle (front wheel up positive), within `rover.fork_limits_deg`.
    pub fork: f64,
    /// Roll (left side up positive), in [−60°, 60°].
    pub roll: f64,
    /// Pitch (nose up positive), in [−60°, 60°].
    pub pitch: f64,
}

impl RoverState {
    /// A rover standing on a uniform plane with the given roll and pitch (all other angles 0).
    pub fn plane(roll: f64, pitch: f64) -> Self {
        Self {
            roll,
            pitch,
            ..Self::default()
        }
    }

    /// Builds a state from angles in degrees (the order of the state file).
    pub fn from_degrees(
        contact_deg: [f64; WHEELS],
        bogie_deg: [f64; 2],
        fork_deg: f64,
        roll_deg: f64,
        pitch_deg: f64,
    ) -> Self {
        Self {
            contact_angle: contact_deg.map(f64::to_radians),
            bogie: bogie_deg.map(f64::to_radians),
            fork: fork_deg.to_radians(),
            roll: roll_deg.to_radians(),
            pitch: pitch_deg.to_radians(),
        }
    }

    /// Every field with its name.
    pub fn fields(&self) -> [(StateField, f64); 11] {
        let c = self.contact_angle;
        [
            (StateField::ContactAngle(Wheel::Front), c[0]),
            (StateField::ContactAngle(Wheel::LeftFront), c[1]),
            (StateField::ContactAngle(Wheel::LeftRear), c[2]),
            (StateField::ContactAngle(Wheel::RightFront), c[3]),
            (StateField::ContactAngle(Wheel::RightRear), c[4]),
            (StateField::ContactAngle(Wheel::Rear), c[5]),
            (StateField::Bogie(0), self.bogie[0]),
            (StateField::Bogie(1), self.bogie[1]),
            (StateField::Fork, self.fork),
            (StateField::Roll, self.roll),
            (StateField::Pitch, self.pitch),
        ]
    }

    fn field_mut(&mut self, f: StateField) -> &mut f64 {
        match f {
            StateField::ContactAngle(w) => &mut self.contact_angle[w.index()],
            StateField::Bogie(side) => &mut self.bogie[side.min(1)],
            StateField::Fork => &mut self.fork,
            StateField::Roll => &mut self.roll,
            StateField::Pitch => &mut self.pitch,
        }
    }
}

impl From<&shm_types::State> for RoverState {
    fn from(s: &shm_types::State) -> Self {
        Self {
            contact_angle: s.contact_angle_rad,
            bogie: s.bogie_rad,
            fork: s.fork_rad,
            roll: s.roll_rad,
            pitch: s.pitch_rad,
        }
    }
}

/// A field of [`RoverState`], displayed by its name in the state file (`rover solve --state`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StateField {
    /// `contact_angles_deg[i]`.
    ContactAngle(Wheel),
    /// `bogie_deg[side]` (0 left, 1 right).
    Bogie(usize),
    /// `fork_deg`.
    Fork,
    /// `roll_deg`.
    Roll,
    /// `pitch_deg`.
    Pitch,
}

impl fmt::Display for StateField {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::ContactAngle(w) => write!(f, "contact_angles_deg[{}] ({})", w.index(), w.name()),
            Self::Bogie(s) => write!(
                f,
                "bogie_deg[{s}] ({})",
                if *s == 0 { "left" } else { "right" }
            ),
            Self::Fork => f.write_str("fork_deg"),
            Self::Roll => f.write_str("roll_deg"),
            Self::Pitch => f.write_str("pitch_deg"),
        }
    }
}

/// A set of unknowns or equations (bit i = index i), displayed by name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct NameSet {
    /// Bit mask.
    pub bits: u32,
    /// True: the bits index [`EQUATION_NAMES`]; false: [`UNKNOWN_NAMES`].
    pub equations: bool,
}

impl NameSet {
    /// The names in the set.
    pub fn names(&self) -> impl Iterator<Item = &'static str> + '_ {
        let table: &'static [&'static str] = if self.equations {
            &EQUATION_NAMES
        } else {
            &UNKNOWN_NAMES
        };
        table
            .iter()
            .enumerate()
            .filter(|(i, _)| self.bits & (1 << i) != 0)
            .map(|(_, n)| *n)
    }
}

impl fmt::Display for NameSet {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (k, n) in self.names().enumerate() {
            if k > 0 {
                f.write_str(", ")?;
            }
            f.write_str(n)?;
        }
        Ok(())
    }
}

/// Why a state has no usable model. Heap-free (`Copy`), so the optimiser can carry it in its
/// per-tick result.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum ModelError {
    /// A state field is NaN or infinite.
    #[error("{field}: {value} is not a finite number")]
    NotFinite {
        /// The field.
        field: StateField,
        /// Its value (radians).
        value: f64,
    },
    /// A state field lies outside its physical range.
    #[error(
        "{field}: {:.3}° is outside the physical range [{:.1}°, {:.1}°]",
        value.to_degrees(), min.to_degrees(), max.to_degrees()
    )]
    OutOfRange {
        /// The field.
        field: StateField,
        /// Its value (radians).
        value: f64,
        /// Lower limit (radians).
        min: f64,
        /// Upper limit (radians).
        max: f64,
    },
    /// The 15 equations are not independent for this state (singular geometry).
    #[error(
        "degenerate state: the model equations have rank {rank} of {EQUATIONS} \
         (condition {condition:.2e}); dependent equations: {equations}"
    )]
    DependentEquations {
        /// Numerical rank of `M` (15 when regular).
        rank: usize,
        /// Condition number of the row-normalised force equations.
        condition: f64,
        /// The equations of the (near) dependency.
        equations: NameSet,
    },
    /// The normal and lateral forces are not determined by the torques (a wheel cannot carry
    /// load, or an internal force can grow without bound).
    #[error(
        "degenerate state: the forces {unknowns} are not determined by the wheel torques \
         (condition {condition:.2e}): a wheel cannot carry load in this geometry"
    )]
    UndeterminedForces {
        /// Condition number of the normal/lateral force columns.
        condition: f64,
        /// The unknowns of the undetermined combination.
        unknowns: NameSet,
    },
}

impl ModelError {
    /// True for the degenerate-geometry errors (as opposed to bad input).
    pub fn is_degenerate(&self) -> bool {
        matches!(
            self,
            Self::DependentEquations { .. } | Self::UndeterminedForces { .. }
        )
    }

    /// The state field at fault, for bad-input errors.
    pub fn field(&self) -> Option<StateField> {
        match self {
            Self::NotFinite { field, .. } | Self::OutOfRange { field, .. } => Some(*field),
            _ => None,
        }
    }
}

/// The model for one state, in physical units, plus its reduced parametrisation.
#[derive(Debug, Clone)]
pub struct ModelMatrices {
    /// `M` (15×20): rows in [`EQUATION_NAMES`] order (N for forces, N·m for moments), columns in
    /// [`UNKNOWN_NAMES`] order.
    pub m: [[f64; UNKNOWNS]; EQUATIONS],
    /// `R` (15): the gravity and spring terms moved to the right-hand side.
    pub r: [f64; EQUATIONS],
    /// Wheel axles in the body frame.
    pub axle: [V3; WHEELS],
    /// Contact points in the body frame.
    pub contact_point: [V3; WHEELS],
    /// Contact normals `n_i = (−sin γ, 0, cos γ)`.
    pub normal: [V3; WHEELS],
    /// Traction directions `t_i = (cos γ, 0, sin γ)`.
    pub tangent: [V3; WHEELS],
    /// Condition number of the row-normalised force equations (9×14): the pivoted-QR estimate
    /// `|r_11|/|r_nn|` (a lower bound within a factor 768), replaced by the SVD value when the
    /// estimate exceeds `MAX_CONDITION / 1000`.
    pub condition: f64,
    /// The same for their normal/lateral force columns (9×8).
    pub force_condition: f64,
    pub(crate) red: Reduced,
}

/// `x = x0 + Z z` over the 14 forces (N 0..6, T 6..12, L_front 12, L_rear 13).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Reduced {
    pub x0: [f64; FORCES],
    pub z: [[f64; FREEDOM]; FORCES],
}

impl Reduced {
    pub(crate) fn force(&self, k: usize, z: &[f64; FREEDOM]) -> f64 {
        let row = &self.z[k];
        let mut v = self.x0[k];
        for j in 0..FREEDOM {
            v += row[j] * z[j];
        }
        v
    }

    pub(crate) fn forces(&self, z: &[f64; FREEDOM]) -> [f64; FORCES] {
        std::array::from_fn(|k| self.force(k, z))
    }
}

/// Forces and torques of one solution, in wheel order.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Forces {
    /// Normal forces N (N).
    pub normal: [f64; WHEELS],
    /// Traction forces T (N).
    pub traction: [f64; WHEELS],
    /// Lateral forces of the front and rear wheels (N).
    pub lateral: [f64; 2],
    /// Motor torques M = R·T (N·m).
    pub torque: [f64; WHEELS],
}

impl Forces {
    pub(crate) fn from_x(x: &[f64; FORCES], radius: f64) -> Self {
        let normal: [f64; WHEELS] = std::array::from_fn(|i| x[i]);
        let traction: [f64; WHEELS] = std::array::from_fn(|i| x[WHEELS + i]);
        Self {
            normal,
            traction,
            lateral: [x[COL_L_FRONT], x[COL_L_REAR]],
            torque: traction.map(|t| t * radius),
        }
    }

    /// The unknown vector `U` in [`UNKNOWN_NAMES`] order.
    pub fn unknowns(&self) -> [f64; UNKNOWNS] {
        let mut u = [0.0; UNKNOWNS];
        u[..WHEELS].copy_from_slice(&self.normal);
        u[WHEELS..2 * WHEELS].copy_from_slice(&self.traction);
        u[COL_L_FRONT] = self.lateral[0];
        u[COL_L_REAR] = self.lateral[1];
        u[2 * WHEELS + 2..].copy_from_slice(&self.torque);
        u
    }

    /// Per-wheel friction demand `|T_i|/N_i` (+∞ where `N_i ≤ 0`).
    pub fn ratios(&self) -> [f64; WHEELS] {
        std::array::from_fn(|i| ratio(self.traction[i].abs(), self.normal[i]))
    }

    /// Per-wheel friction demand with the lateral forces, `‖(T_i, L_i)‖/N_i` for the front and
    /// rear wheels, `|T_i|/N_i` for the bogie wheels.
    pub fn ratios_3d(&self) -> [f64; WHEELS] {
        std::array::from_fn(|i| {
            let l = match i {
                0 => self.lateral[0],
                5 => self.lateral[1],
                _ => 0.0,
            };
            ratio(self.traction[i].hypot(l), self.normal[i])
        })
    }

    /// `max_i |T_i|/N_i`: the friction coefficient these forces need (+∞ if a wheel has N ≤ 0).
    pub fn mu(&self) -> f64 {
        self.ratios().iter().fold(0.0, |a, &b| a.max(b))
    }

    /// As [`Forces::mu`] with the lateral forces of the front and rear wheels.
    pub fn mu_3d(&self) -> f64 {
        self.ratios_3d().iter().fold(0.0, |a, &b| a.max(b))
    }
}

fn ratio(num: f64, den: f64) -> f64 {
    if den > 0.0 {
        num / den
    } else if num == 0.0 && den == 0.0 {
        0.0
    } else {
        f64::INFINITY
    }
}

impl ModelMatrices {
    /// Relative residual of `M U = R`: the largest row residual divided by that row's scale
    /// `‖M_r‖₁ · ‖U‖∞ + |R_r|` (the size of the terms the row balances).
    pub fn residual(&self, u: &[f64; UNKNOWNS]) -> f64 {
        let umax = u.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        let mut worst: f64 = 0.0;
        for (row, &rhs) in self.m.iter().zip(self.r.iter()) {
            let mut acc = -rhs;
            let mut l1 = 0.0;
            for (a, x) in row.iter().zip(u.iter()) {
                acc += a * x;
                l1 += a.abs();
            }
            let scale = l1 * umax + rhs.abs();
            if !acc.is_finite() {
                return f64::INFINITY;
            }
            if scale > 0.0 {
                worst = worst.max(acc.abs() / scale);
            }
        }
        worst
    }

    pub(crate) fn reduced(&self) -> &Reduced {
        &self.red
    }
}

/// Builds [`ModelMatrices`] for states of one rover.
#[derive(Debug, Clone)]
pub struct RoverModel {
    rover: rover_config::Rover,
    links: bool,
    radius: f64,
    torque_max: f64,
    normal_min: f64,
}

/// A point mass.
#[derive(Debug, Clone, Copy)]
struct Mass {
    m: f64,
    p: V3,
}

impl RoverModel {
    /// The model of `rover` with the switches of `model`.
    pub fn new(rover: &rover_config::Rover, model: &rover_config::Model) -> Self {
        Self {
            rover: rover.clone(),
            links: model.include_link_weights,
            radius: rover.wheel_radius(),
            torque_max: rover.torque_max_nm,
            normal_min: rover.normal_min_n,
        }
    }

    /// The rover geometry.
    pub fn rover(&self) -> &rover_config::Rover {
        &self.rover
    }
    /// Wheel radius R (m).
    pub fn radius(&self) -> f64 {
        self.radius
    }
    /// Motor saturation |M_i| ≤ this (N·m).
    pub fn torque_max(&self) -> f64 {
        self.torque_max
    }
    /// Traction bound implied by the saturation, `M_max / R` (N).
    pub fn traction_max(&self) -> f64 {
        self.torque_max / self.radius
    }
    /// Smallest admissible normal force (N).
    pub fn normal_min(&self) -> f64 {
        self.normal_min
    }
    /// Whether link weights are modelled.
    pub fn include_link_weights(&self) -> bool {
        self.links
    }

    /// Total modelled mass (kg): body, wheels, steering, and links when switched on.
    pub fn mass(&self) -> f64 {
        let r = &self.rover;
        let mut m = r.body_mass_kg + 6.0 * r.wheel_mass_kg + 2.0 * r.steering_mass_kg;
        if self.links {
            m += r.fork_link_mass_kg + 2.0 * r.bogie_link_mass_kg;
        }
        m
    }

    /// Modelled weight m·g (N).
    pub fn weight(&self) -> f64 {
        self.mass() * crate::geometry::GRAVITY
    }

    /// Checks a state: finite, and every angle within its documented physical range (bogie and
    /// fork angles up to [`STOP_SLACK`] beyond their stops, which [`RoverModel::sanitise`] then
    /// clamps to the stop).
    pub fn validate(&self, s: &RoverState) -> Result<(), ModelError> {
        for (field, value) in s.fields() {
            if !value.is_finite() {
                return Err(ModelError::NotFinite { field, value });
            }
            let (min, max) = self.limits(field);
            let slack = match field {
                StateField::Bogie(_) | StateField::Fork => STOP_SLACK,
                _ => LIMIT_SLACK,
            };
            if value < min - slack || value > max + slack {
                return Err(ModelError::OutOfRange {
                    field,
                    value,
                    min,
                    max,
                });
            }
        }
        Ok(())
    }

    /// Physical range (radians) of a state field.
    pub fn limits(&self, field: StateField) -> (f64, f64) {
        let r = &self.rover;
        match field {
            StateField::ContactAngle(_) => (-CONTACT_LIMIT, CONTACT_LIMIT),
            StateField::Bogie(_) => {
                let b = r.bogie_limit_deg.to_radians();
                (-b, b)
            }
            StateField::Fork => (
                r.fork_limits_deg[0].to_radians(),
                r.fork_limits_deg[1].to_radians(),
            ),
            StateField::Roll | StateField::Pitch => (-ATTITUDE_LIMIT, ATTITUDE_LIMIT),
        }
    }

    /// The state with NaN replaced by 0 and every field clamped to its range (the fallback
    /// answer to a bad input; a joint just past its stop solved at the stop).
    pub fn sanitise(&self, s: &RoverState) -> RoverState {
        let mut out = *s;
        for (field, value) in s.fields() {
            let (lo, hi) = self.limits(field);
            *out.field_mut(field) = if value.is_nan() {
                0.0
            } else {
                value.clamp(lo, hi)
            };
        }
        out
    }

    /// Axle positions for a state.
    pub fn axles(&self, s: &RoverState) -> [V3; WHEELS] {
        let r = &self.rover;
        let pf = r.fork_pivot_m;
        let front = add(pf, rot_up(s.fork, sub(r.front_axle_m, pf)));
        let half = 0.5 * r.bogie_wheel_spacing_m;
        let pl = r.bogie_pivot_m;
        let pr = [pl[0], -pl[1], pl[2]];
        let bogie = |p: V3, beta: f64, dx: f64| add(p, rot_up(beta, [dx, 0.0, -p[2]]));
        [
            front,
            bogie(pl, s.bogie[0], half),
            bogie(pl, s.bogie[0], -half),
            bogie(pr, s.bogie[1], half),
            bogie(pr, s.bogie[1], -half),
            r.rear_axle_m,
        ]
    }

    fn bogie_pivots(&self) -> [V3; 2] {
        let pl = self.rover.bogie_pivot_m;
        [pl, [pl[0], -pl[1], pl[2]]]
    }

    /// Builds and checks the model: validation of the state, then the rank checks.
    pub fn build(&self, s: &RoverState) -> Result<ModelMatrices, ModelError> {
        self.validate(s)?;
        self.build_unchecked(&self.sanitise(s))
    }

    /// Builds the model without validating the state ranges (the rank checks still run).
    pub fn build_unchecked(&self, s: &RoverState) -> Result<ModelMatrices, ModelError> {
        let mut mm = self.assemble(s);
        reduce(&mut mm)?;
        Ok(mm)
    }

    /// The matrices `M`, `R` without any check or reduction (for printing a degenerate model).
    pub fn assemble_only(&self, s: &RoverState) -> ModelMatrices {
        self.assemble(s)
    }

    fn assemble(&self, s: &RoverState) -> ModelMatrices {
        let r = &self.rover;
        let rad = self.radius;
        let g = gravity_body(s.roll, s.pitch);
        let axle = self.axles(s);
        let normal: [V3; WHEELS] = std::array::from_fn(|i| {
            let (sg, cg) = s.contact_angle[i].sin_cos();
            [-sg, 0.0, cg]
        });
        let tangent: [V3; WHEELS] = std::array::from_fn(|i| {
            let (sg, cg) = s.contact_angle[i].sin_cos();
            [cg, 0.0, sg]
        });
        let contact_point: [V3; WHEELS] =
            std::array::from_fn(|i| sub(axle[i], scale(rad, normal[i])));

        let pf = r.fork_pivot_m;
        let front_steer = Mass {
            m: r.steering_mass_kg,
            p: add(
                axle[Wheel::Front.index()],
                rot_up(s.fork, [0.0, 0.0, r.steering_height_m]),
            ),
        };
        let rear_steer = Mass {
            m: r.steering_mass_kg,
            p: add(axle[Wheel::Rear.index()], [0.0, 0.0, r.steering_height_m]),
        };
        let fork_link = Mass {
            m: if self.links { r.fork_link_mass_kg } else { 0.0 },
            p: scale(0.5, add(pf, axle[Wheel::Front.index()])),
        };
        let pivots = self.bogie_pivots();
        let bogie_link_mass = if self.links {
            r.bogie_link_mass_kg
        } else {
            0.0
        };
        let wheel_mass = |i: usize| Mass {
            m: r.wheel_mass_kg,
            p: axle[i],
        };

        let mut masses: [Mass; 12] = [Mass {
            m: 0.0,
            p: [0.0; 3],
        }; 12];
        masses[0] = Mass {
            m: r.body_mass_kg,
            p: r.body_com_m,
        };
        for (i, slot) in masses[1..=WHEELS].iter_mut().enumerate() {
            *slot = wheel_mass(i);
        }
        masses[7] = front_steer;
        masses[8] = rear_steer;
        masses[9] = fork_link;
        masses[10] = Mass {
            m: bogie_link_mass,
            p: pivots[0],
        };
        masses[11] = Mass {
            m: bogie_link_mass,
            p: pivots[1],
        };

        let mut m = [[0.0; UNKNOWNS]; EQUATIONS];
        let mut rhs = [0.0; EQUATIONS];

        // Whole rover: Σ F_i + Σ m_k g = 0 and Σ c_i × F_i + Σ p_k × m_k g = 0 (about the origin).
        let ey = [0.0, 1.0, 0.0];
        for w in Wheel::ALL {
            let i = w.index();
            let mn = cross(contact_point[i], normal[i]);
            let mt = cross(contact_point[i], tangent[i]);
            for k in 0..3 {
                m[k][col_n(w)] = normal[i][k];
                m[k][col_t(w)] = tangent[i][k];
                m[3 + k][col_n(w)] = mn[k];
                m[3 + k][col_t(w)] = mt[k];
            }
            let lcol = match w {
                Wheel::Front => Some(COL_L_FRONT),
                Wheel::Rear => Some(COL_L_REAR),
                _ => None,
            };
            if let Some(lc) = lcol {
                let ml = cross(contact_point[i], ey);
                for k in 0..3 {
                    m[k][lc] = ey[k];
                    m[3 + k][lc] = ml[k];
                }
            }
        }
        for mass in &masses {
            let f = scale(mass.m, g);
            let mo = cross(mass.p, f);
            for k in 0..3 {
                rhs[k] -= f[k];
                rhs[3 + k] -= mo[k];
            }
        }

        // Bogies: y-moment about each pivot of its two wheels' contact forces and weights.
        for (side, pivot) in pivots.iter().enumerate() {
            let row = 6 + side;
            let wheels = if side == 0 {
                [Wheel::LeftFront, Wheel::LeftRear]
            } else {
                [Wheel::RightFront, Wheel::RightRear]
            };
            for w in wheels {
                let i = w.index();
                let arm = sub(contact_point[i], *pivot);
                m[row][col_n(w)] = cross_y(arm, normal[i]);
                m[row][col_t(w)] = cross_y(arm, tangent[i]);
                rhs[row] -= cross_y(sub(axle[i], *pivot), scale(r.wheel_mass_kg, g));
            }
            // The bogie link's own weight acts at the pivot: no moment about it.
        }

        // Fork: y-moment about the fork pivot of the front contact force, the front wheel,
        // the front steering (and the fork link) weights, plus the spring moment.
        {
            let row = 8;
            let i = Wheel::Front.index();
            let arm = sub(contact_point[i], pf);
            m[row][col_n(Wheel::Front)] = cross_y(arm, normal[i]);
            m[row][col_t(Wheel::Front)] = cross_y(arm, tangent[i]);
            // L_front is along y: no y-moment.
            for mass in [wheel_mass(i), front_steer, fork_link] {
                rhs[row] -= cross_y(sub(mass.p, pf), scale(mass.m, g));
            }
            rhs[row] -= r.fork_spring_moment(s.fork);
        }

        // Wheels: T_i R − M_i = 0.
        for w in Wheel::ALL {
            let row = 9 + w.index();
            m[row][col_t(w)] = rad;
            m[row][col_m(w)] = -1.0;
        }

        ModelMatrices {
            m,
            r: rhs,
            axle,
            contact_point,
            normal,
            tangent,
            condition: f64::NAN,
            force_condition: f64::NAN,
            red: Reduced {
                x0: [0.0; FORCES],
                z: [[0.0; FREEDOM]; FORCES],
            },
        }
    }
}

/// Householder QR with column pivoting of an R×C matrix (R ≥ C), in place: the upper triangle
/// of `a` becomes R (columns in `perm` order), `vs[k]` holds the k-th unit reflector.
fn pivoted_qr<const R: usize, const C: usize>(
    a: &mut [[f64; C]; R],
    vs: &mut [[f64; R]; C],
    perm: &mut [usize; C],
) {
    *perm = std::array::from_fn(|j| j);
    let mut norms: [f64; C] = std::array::from_fn(|j| (0..R).map(|i| a[i][j] * a[i][j]).sum());
    for k in 0..C {
        // Pivot: the remaining column of largest norm (recomputed: C is tiny).
        let mut p = k;
        for j in k..C {
            norms[j] = (k..R).map(|i| a[i][j] * a[i][j]).sum();
            if norms[j] > norms[p] {
                p = j;
            }
        }
        if p != k {
            for row in a.iter_mut() {
                row.swap(k, p);
            }
            perm.swap(k, p);
            norms.swap(k, p);
        }
        let norm = norms[k].sqrt();
        let v = &mut vs[k];
        *v = [0.0; R];
        if norm == 0.0 {
            continue;
        }
        let alpha = if a[k][k] > 0.0 { -norm } else { norm };
        for i in k..R {
            v[i] = a[i][k];
        }
        v[k] -= alpha;
        let vn: f64 = (k..R).map(|i| v[i] * v[i]).sum::<f64>().sqrt();
        if vn == 0.0 {
            continue;
        }
        for vi in v[k..].iter_mut() {
            *vi /= vn;
        }
        for j in k..C {
            let mut d = 0.0;
            for i in k..R {
                d += v[i] * a[i][j];
            }
            if d != 0.0 {
                for i in k..R {
                    a[i][j] -= 2.0 * v[i] * d;
                }
            }
        }
    }
}

/// Applies `Q = H_0 H_1 … H_{C−1}` to `x`.
fn apply_q<const R: usize, const C: usize>(vs: &[[f64; R]; C], x: &mut [f64; R]) {
    for v in vs.iter().rev() {
        let d: f64 = (0..R).map(|i| v[i] * x[i]).sum();
        if d != 0.0 {
            for i in 0..R {
                x[i] -= 2.0 * v[i] * d;
            }
        }
    }
}

/// |r_11| / |r_nn| of a pivoted QR: a lower bound on the condition number, within a factor
/// √n·2^(n−1) of it.
fn qr_condition<const R: usize, const C: usize>(a: &[[f64; C]; R]) -> f64 {
    let first = a[0][0].abs();
    let last = a[C - 1][C - 1].abs();
    if last > 0.0 {
        first / last
    } else {
        f64::INFINITY
    }
}

/// A QR estimate above this is confirmed by an SVD before a state is called degenerate: for
/// n ≤ 9, √n·2^(n−1) ≤ 768, so an estimate below it means a true condition below
/// [`MAX_CONDITION`].
const QR_SUSPICIOUS: f64 = MAX_CONDITION / 1000.0;

/// Rank checks and the null-space parametrisation of the 9 force equations.
fn reduce(mm: &mut ModelMatrices) -> Result<(), ModelError> {
    // Force equations with the motor torques eliminated, rows normalised, as Aᵀ (14×9).
    let mut at = [[0.0; FORCE_EQUATIONS]; FORCES];
    let mut b = [0.0; FORCE_EQUATIONS];
    for k in 0..FORCE_EQUATIONS {
        let row = &mm.m[k];
        let norm = row[..FORCES].iter().map(|v| v * v).sum::<f64>().sqrt();
        if !(norm.is_finite() && norm > 0.0 && mm.r[k].is_finite()) {
            return Err(dependent(mm, f64::INFINITY));
        }
        for j in 0..FORCES {
            at[j][k] = row[j] / norm;
        }
        b[k] = mm.r[k] / norm;
    }
    let a_rows = at; // normalised rows, kept for the force-column check
    let mut vs = [[0.0; FORCES]; FORCE_EQUATIONS];
    let mut perm = [0usize; FORCE_EQUATIONS];
    pivoted_qr(&mut at, &mut vs, &mut perm);
    let mut condition = qr_condition(&at);
    if !(condition <= QR_SUSPICIOUS) {
        let rmat = SMatrix::<f64, FORCE_EQUATIONS, FORCE_EQUATIONS>::from_fn(|i, j| {
            if j >= i { at[i][j] } else { 0.0 }
        });
        let sv = rmat.singular_values();
        let (smax, smin) = (sv.max(), sv.min());
        condition = if smin > 0.0 {
            smax / smin
        } else {
            f64::INFINITY
        };
    }
    mm.condition = condition;
    if !(condition <= MAX_CONDITION) {
        return Err(dependent(mm, condition));
    }

    // Normal and lateral force columns (9×8) must have full column rank.
    let cols = [0usize, 1, 2, 3, 4, 5, COL_L_FRONT, COL_L_REAR];
    let mut anl: [[f64; 8]; FORCE_EQUATIONS] =
        std::array::from_fn(|i| std::array::from_fn(|j| a_rows[cols[j]][i]));
    let anl_orig = anl;
    let mut vs8 = [[0.0; FORCE_EQUATIONS]; 8];
    let mut perm8 = [0usize; 8];
    pivoted_qr(&mut anl, &mut vs8, &mut perm8);
    let mut fc = qr_condition(&anl);
    if !(fc <= QR_SUSPICIOUS) {
        let m = SMatrix::<f64, FORCE_EQUATIONS, 8>::from_fn(|i, j| anl_orig[i][j]);
        let sv = m.singular_values();
        let (smax, smin) = (sv.max(), sv.min());
        fc = if smin > 0.0 {
            smax / smin
        } else {
            f64::INFINITY
        };
    }
    mm.force_condition = fc;
    if !(fc <= MAX_CONDITION) {
        let anl = SMatrix::<f64, FORCE_EQUATIONS, 8>::from_fn(|i, j| anl_orig[i][j]);
        let mut unknowns = NameSet::default();
        let svd = anl.svd(false, true);
        if let Some(vt) = &svd.v_t {
            // Right singular vectors of the (near) null space: the undetermined combinations.
            let sv = &svd.singular_values;
            let smax = sv.max();
            let smin = sv.min();
            for k in 0..8 {
                if !(sv[k] <= smax / MAX_CONDITION || sv[k] == smin) {
                    continue;
                }
                let v = vt.row(k);
                let vmax = v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
                for (j, &c) in cols.iter().enumerate() {
                    if v[j].abs() > 0.1 * vmax {
                        unknowns.bits |= 1 << c;
                    }
                }
            }
        }
        return Err(ModelError::UndeterminedForces {
            condition: fc,
            unknowns,
        });
    }

    // Min-norm particular solution: Aᵀ Π = Q1 R, so Rᵀ y = Πᵀ b and x0 = Q1 y.
    let mut y = [0.0; FORCES];
    for i in 0..FORCE_EQUATIONS {
        let mut acc = b[perm[i]];
        for k in 0..i {
            acc -= at[k][i] * y[k];
        }
        y[i] = acc / at[i][i];
    }
    apply_q(&vs, &mut y);
    let x0 = y;
    // Null space: Q applied to the last unit vectors.
    let mut z = [[0.0; FREEDOM]; FORCES];
    for j in 0..FREEDOM {
        let mut e = [0.0; FORCES];
        e[FORCE_EQUATIONS + j] = 1.0;
        apply_q(&vs, &mut e);
        for i in 0..FORCES {
            z[i][j] = e[i];
        }
    }
    mm.red = Reduced { x0, z };
    Ok(())
}

fn dependent(mm: &ModelMatrices, condition: f64) -> ModelError {
    // Name the equations of the (near) dependency: the left singular vector of the smallest
    // singular value of the row-normalised force equations.
    let a = SMatrix::<f64, FORCE_EQUATIONS, FORCES>::from_fn(|i, j| {
        let n = mm.m[i][..FORCES].iter().map(|v| v * v).sum::<f64>().sqrt();
        if n > 0.0 { mm.m[i][j] / n } else { 0.0 }
    });
    let mut equations = NameSet {
        bits: 0,
        equations: true,
    };
    let svd = a.svd(true, false);
    let smax = svd.singular_values.max();
    let rank = 6 + svd
        .singular_values
        .iter()
        .filter(|&&s| s > smax / MAX_CONDITION)
        .count();
    if let Some(u) = svd.u {
        let sv = &svd.singular_values;
        let smin = sv.min();
        for k in 0..FORCE_EQUATIONS {
            if !(sv[k] <= smax / MAX_CONDITION || sv[k] == smin) {
                continue;
            }
            let col = u.column(k);
            let cmax = col.iter().fold(0.0f64, |m, x| m.max(x.abs()));
            for i in 0..FORCE_EQUATIONS {
                if col[i].abs() > 0.1 * cmax {
                    equations.bits |= 1 << i;
                }
            }
        }
    }
    ModelError::DependentEquations {
        rank,
        condition,
        equations,
    }
}
