//! Wheel odometry: the body speed one wheel implies if it rolls without slipping.
//!
//! A wheel rolling on the ground at body-frame contact angle θ (from straight down, positive
//! towards the front) moves its centre along the ground tangent `(cos θ, 0, sin θ)` at
//! `R·Ω`, where Ω is the wheel's absolute rate about its axle: the encoder rate (relative to the
//! carrier) plus the carrier's own rate about y. The carrier turns with the body (gyro ω_y) and,
//! for the fork and bogies, relative to it (a link angle β, front wheel up positive, is a rotation
//! about −y, so it adds −β̇). The body origin's forward speed then follows by removing the
//! rigid-body part ω × p and the link's relative motion from the centre's velocity:
//!
//! `V = (ω_enc + ω_y − β̇)·R·cos θ − (ω_y p_z − ω_z p_y) − β̇·(∂p/∂β)_x`.

use rover_config::Rover;
use shm_types::{WHEELS, Wheel};

/// What a wheel's axle is attached to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Carrier {
    /// The main body (rear wheel).
    Body,
    /// The spring-suspended fork (front wheel).
    Fork,
    /// A bogie: 0 left, 1 right.
    Bogie(usize),
}

impl Carrier {
    /// The carrier of a wheel.
    pub fn of(w: Wheel) -> Self {
        match (w, w.bogie_side()) {
            (_, Some(side)) => Carrier::Bogie(side),
            (Wheel::Front, None) => Carrier::Fork,
            _ => Carrier::Body,
        }
    }

    /// The carrier's angle relative to the body (rad): bogie angle of its side, fork angle, or 0.
    pub fn angle(self, bogie: [f64; 2], fork: f64) -> f64 {
        match self {
            Carrier::Body => 0.0,
            Carrier::Fork => fork,
            Carrier::Bogie(s) => bogie[s],
        }
    }
}

/// Where a wheel's axle sits: a pivot in the body frame and the lever from the pivot to the axle
/// (x, z) at link angle 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WheelMount {
    /// The link it hangs on.
    pub carrier: Carrier,
    /// Pivot (body frame, m); for the rear wheel, the axle itself.
    pub pivot: [f64; 3],
    /// Pivot → axle (x, z) at link angle 0 (m).
    pub lever: [f64; 2],
}

impl WheelMount {
    /// Rotation of the lever by link angle `beta` (front wheel up positive = about −y).
    fn rotated(&self, beta: f64) -> [f64; 2] {
        let (s, c) = beta.sin_cos();
        let [x, z] = self.lever;
        [x * c - z * s, x * s + z * c]
    }

    /// Axle position in the body frame at link angle `beta`.
    pub fn axle(&self, beta: f64) -> [f64; 3] {
        let [x, z] = self.rotated(beta);
        [self.pivot[0] + x, self.pivot[1], self.pivot[2] + z]
    }

    /// x component of ∂(axle)/∂beta.
    fn daxle_x(&self, beta: f64) -> f64 {
        let (s, c) = beta.sin_cos();
        let [x, z] = self.lever;
        -x * s - z * c
    }
}

/// The six wheel mounts and the wheel radius.
#[derive(Debug, Clone, PartialEq)]
pub struct Geometry {
    /// Mounts in wheel order.
    pub mounts: [WheelMount; WHEELS],
    /// Wheel radius (m).
    pub radius: f64,
}

/// Rates and angles one odometry step needs.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Motion {
    /// Body angular rate (rad/s, body frame; zero when the gyro is invalid).
    pub gyro: [f64; 3],
    /// Bogie angles and their rates (rad, rad/s).
    pub bogie: [f64; 2],
    /// Bogie angle rates.
    pub bogie_rate: [f64; 2],
    /// Fork angle.
    pub fork: f64,
    /// Fork angle rate.
    pub fork_rate: f64,
}

impl Geometry {
    /// The launch file's rover.
    pub fn new(r: &Rover) -> Self {
        let bogie = |side: usize, front: bool| {
            let y = if side == 0 {
                r.bogie_pivot_m[1]
            } else {
                -r.bogie_pivot_m[1]
            };
            let dx = if front { 0.5 } else { -0.5 } * r.bogie_wheel_spacing_m;
            WheelMount {
                carrier: Carrier::Bogie(side),
                pivot: [r.bogie_pivot_m[0], y, r.bogie_pivot_m[2]],
                // Axles lie at pivot.x ± spacing/2, z = 0 (body frame) at bogie angle 0.
                lever: [dx, -r.bogie_pivot_m[2]],
            }
        };
        let mounts = Wheel::ALL.map(|w| match w {
            Wheel::Front => WheelMount {
                carrier: Carrier::Fork,
                pivot: r.fork_pivot_m,
                lever: [
                    r.front_axle_m[0] - r.fork_pivot_m[0],
                    r.front_axle_m[2] - r.fork_pivot_m[2],
                ],
            },
            Wheel::LeftFront => bogie(0, true),
            Wheel::LeftRear => bogie(0, false),
            Wheel::RightFront => bogie(1, true),
            Wheel::RightRear => bogie(1, false),
            Wheel::Rear => WheelMount {
                carrier: Carrier::Body,
                pivot: r.rear_axle_m,
                lever: [0.0, 0.0],
            },
        });
        Self {
            mounts,
            radius: r.wheel_radius(),
        }
    }

    /// Body-origin forward speed (m/s) implied by wheel `w` rolling without slip at encoder rate
    /// `rate` (rad/s) and body-frame contact angle `contact` (rad).
    pub fn body_speed(&self, w: Wheel, rate: f64, contact: f64, m: &Motion) -> f64 {
        let mount = &self.mounts[w.index()];
        let (beta, beta_rate) = match mount.carrier {
            Carrier::Body => (0.0, 0.0),
            Carrier::Fork => (m.fork, m.fork_rate),
            Carrier::Bogie(s) => (m.bogie[s], m.bogie_rate[s]),
        };
        let p = mount.axle(beta);
        let [_, wy, wz] = m.gyro;
        let omega = rate + wy - beta_rate;
        let centre_x = omega * self.radius * contact.cos();
        let rigid_x = wy * p[2] - wz * p[1];
        let link_x = beta_rate * mount.daxle_x(beta);
        centre_x - rigid_x - link_x
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
        [
            a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0],
        ]
    }
    fn add(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
        [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
    }

    /// Independent construction: the body moves with (V, 0, Vz) and ω; the link turns at β̇.
    /// Find the encoder rate and Vz for which the wheel's contact point does not move (rolling
    /// without slip on rigid ground), by 3D rigid-body velocities.
    fn encoder_rate_for(g: &Geometry, w: Wheel, v: f64, m: &Motion, contact: f64) -> f64 {
        let mount = &g.mounts[w.index()];
        let (beta, beta_rate) = match mount.carrier {
            Carrier::Body => (0.0, 0.0),
            Carrier::Fork => (m.fork, m.fork_rate),
            Carrier::Bogie(s) => (m.bogie[s], m.bogie_rate[s]),
        };
        let p = mount.axle(beta);
        let pivot = mount.pivot;
        let r_link = [p[0] - pivot[0], 0.0, p[2] - pivot[2]];
        let link_w = [0.0, -beta_rate, 0.0];
        let to_contact = [g.radius * contact.sin(), 0.0, -g.radius * contact.cos()];
        // Contact velocity as a function of (enc, vz): linear, so evaluate at three points.
        let contact_vel = |enc: f64, vz: f64| {
            let v_o = [v, 0.0, vz];
            let centre = add(add(v_o, cross(m.gyro, p)), cross(link_w, r_link));
            let wheel_w = add(add(m.gyro, link_w), [0.0, enc, 0.0]);
            add(centre, cross(wheel_w, to_contact))
        };
        let c0 = contact_vel(0.0, 0.0);
        let ce = contact_vel(1.0, 0.0);
        let cz = contact_vel(0.0, 1.0);
        // Solve x and z components = 0 for (enc, vz).
        let (a11, a12, b1) = (ce[0] - c0[0], cz[0] - c0[0], -c0[0]);
        let (a21, a22, b2) = (ce[2] - c0[2], cz[2] - c0[2], -c0[2]);
        let det = a11 * a22 - a12 * a21;
        (b1 * a22 - a12 * b2) / det
    }

    #[test]
    fn inverts_rigid_body_rolling_for_every_wheel() {
        let g = Geometry::new(&Rover::default());
        let m = Motion {
            gyro: [0.05, -0.3, 0.2],
            bogie: [0.25, -0.15],
            bogie_rate: [0.4, -0.6],
            fork: -0.2,
            fork_rate: 0.5,
        };
        for w in Wheel::ALL {
            for contact in [-0.6, 0.0, 0.3, 1.2] {
                let v = 0.1;
                let enc = encoder_rate_for(&g, w, v, &m, contact);
                let est = g.body_speed(w, enc, contact, &m);
                assert!((est - v).abs() < 1e-12, "{w:?} {contact}: {est}");
            }
        }
    }

    #[test]
    fn flat_ground_is_rate_times_radius() {
        let g = Geometry::new(&Rover::default());
        let m = Motion::default();
        for w in Wheel::ALL {
            assert!((g.body_speed(w, 2.0, 0.0, &m) - 2.0 * g.radius).abs() < 1e-15);
        }
    }

    #[test]
    fn mounts_match_the_launch_geometry() {
        let r = Rover::default();
        let g = Geometry::new(&r);
        let front = g.mounts[Wheel::Front.index()].axle(0.0);
        assert!((front[0] - r.front_axle_m[0]).abs() < 1e-15);
        assert!((front[2] - r.front_axle_m[2]).abs() < 1e-15);
        let lf = g.mounts[Wheel::LeftFront.index()].axle(0.0);
        assert!((lf[0] - (r.bogie_pivot_m[0] + 0.5 * r.bogie_wheel_spacing_m)).abs() < 1e-15);
        assert!(lf[2].abs() < 1e-15 && lf[1] > 0.0);
        assert!(g.mounts[Wheel::RightRear.index()].axle(0.0)[1] < 0.0);
        // Positive bogie angle lifts the front wheel.
        let up = g.mounts[Wheel::LeftFront.index()].axle(0.2);
        assert!(up[2] > 0.0);
        assert!(g.mounts[Wheel::LeftRear.index()].axle(0.2)[2] < 0.0);
        assert!(g.mounts[Wheel::Front.index()].axle(0.2)[2] > front[2]);
        assert_eq!(Carrier::of(Wheel::Rear), Carrier::Body);
        assert_eq!(Carrier::of(Wheel::Front), Carrier::Fork);
        assert_eq!(Carrier::of(Wheel::RightFront), Carrier::Bogie(1));
    }
}
