//! The simulated vehicle: a platform's size and limits plus a turning radius, moved by a
//! kinematic model whose input is the path curvature it drives.
//!
//! The model is the kinematic bicycle written in curvature, κ = tan(steer) / wheelbase (for a
//! skid-steer platform κ = yaw rate / speed): over one step at constant κ and speed the
//! footprint centre moves along an exact circular arc. Curvature is clamped to
//! ±1 / `min_turning_radius_m` and speed to [0, `max_speed`].

use crate::world::driving::platform::{Platform, PlatformKind};
use serde::{Deserialize, Serialize};

/// Tightest turning radius of each preset, metres, measured at the footprint centre.
///
/// This project's choice, not a manufacturer's figure: the Warthog is skid-steered and could
/// turn on the spot, but turning about its centre scrubs its tyres, so 1.0 m; the ATV steers
/// its front wheels (about 3.0 m); the small Jackal-like UGV is skid-steered and light
/// (0.5 m).
pub fn turning_radius_m(kind: PlatformKind) -> f64 {
    match kind {
        PlatformKind::Warthog => 1.0,
        PlatformKind::Atv => 3.0,
        PlatformKind::Small => 0.5,
    }
}

/// Where the vehicle is: footprint centre (x, y) in world metres and heading `yaw` (radians,
/// counter-clockwise from +x).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct VehicleState {
    pub x: f64,
    pub y: f64,
    pub yaw: f64,
}

/// What the trials need to know of a platform.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Vehicle {
    /// Footprint width (track), metres.
    pub width: f64,
    /// Footprint length, metres.
    pub length: f64,
    /// Wheelbase, metres (the platform's `length`, which it documents as its wheelbase); only
    /// used to convert between steering angle and curvature.
    pub wheelbase: f64,
    /// Tightest turning radius, metres ([`turning_radius_m`] for the presets).
    pub min_turning_radius_m: f64,
    /// Top speed, m/s: the platform's cruise speed, which the follower drives at.
    pub max_speed: f64,
    /// Steepest pitch or roll before it tips over (or cannot climb), degrees.
    pub max_slope_deg: f64,
}

impl Vehicle {
    /// The vehicle of a platform, with its kind's [`turning_radius_m`].
    pub fn from_platform(platform: &Platform) -> Vehicle {
        Vehicle {
            width: f64::from(platform.width),
            length: f64::from(platform.length),
            wheelbase: f64::from(platform.length),
            min_turning_radius_m: turning_radius_m(platform.kind),
            max_speed: f64::from(platform.speed),
            max_slope_deg: f64::from(platform.max_slope_deg),
        }
    }

    /// The vehicle of a preset platform.
    pub fn from_kind(kind: PlatformKind) -> Vehicle {
        Vehicle::from_platform(&kind.platform())
    }

    /// Largest curvature it can drive, 1/m.
    pub fn max_curvature(&self) -> f64 {
        1.0 / self.min_turning_radius_m
    }

    /// Curvature of a front-wheel steering angle (radians), 1/m.
    pub fn curvature_of_steer(&self, steer: f64) -> f64 {
        steer.tan() / self.wheelbase
    }

    /// Steering angle (radians) that drives curvature `kappa`.
    pub fn steer_of_curvature(&self, kappa: f64) -> f64 {
        (kappa * self.wheelbase).atan()
    }

    /// Where `state` is after `dt` seconds at curvature `kappa` (1/m, positive turns left)
    /// and `speed` (m/s), both clamped to the vehicle's limits first.
    pub fn step(&self, state: VehicleState, kappa: f64, speed: f64, dt: f64) -> VehicleState {
        let k_max = self.max_curvature();
        let kappa = kappa.clamp(-k_max, k_max);
        let s = speed.clamp(0.0, self.max_speed) * dt;
        let turn = kappa * s;
        let (sin0, cos0) = state.yaw.sin_cos();
        let (dx, dy) = if turn.abs() < 1e-9 {
            // Straight (to second order in the turn, exact as it vanishes).
            (
                s * (cos0 - 0.5 * turn * sin0),
                s * (sin0 + 0.5 * turn * cos0),
            )
        } else {
            let (sin1, cos1) = (state.yaw + turn).sin_cos();
            ((sin1 - sin0) / kappa, (cos0 - cos1) / kappa)
        };
        VehicleState {
            x: state.x + dx,
            y: state.y + dy,
            yaw: wrap_angle(state.yaw + turn),
        }
    }
}

/// `a` wrapped into (-π, π].
pub fn wrap_angle(a: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    let w = a.rem_euclid(TAU);
    if w > PI {
        w - TAU
    } else {
        w
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::driving::platform::ALL_PLATFORMS;

    fn origin() -> VehicleState {
        VehicleState {
            x: 0.0,
            y: 0.0,
            yaw: 0.0,
        }
    }

    #[test]
    fn presets_carry_their_platform_and_turning_radius() {
        for kind in ALL_PLATFORMS {
            let p = kind.platform();
            let v = Vehicle::from_platform(&p);
            assert_eq!(v.width, f64::from(p.width));
            assert_eq!(v.length, f64::from(p.length));
            assert_eq!(v.max_speed, f64::from(p.speed));
            assert_eq!(v.max_slope_deg, f64::from(p.max_slope_deg));
            assert_eq!(v.min_turning_radius_m, turning_radius_m(kind));
            let steer = v.steer_of_curvature(0.3);
            assert!((v.curvature_of_steer(steer) - 0.3).abs() < 1e-12);
        }
        assert!(turning_radius_m(PlatformKind::Atv) > turning_radius_m(PlatformKind::Warthog));
        assert!(turning_radius_m(PlatformKind::Warthog) > turning_radius_m(PlatformKind::Small));
    }

    #[test]
    fn straight_steps_move_speed_times_dt_along_the_heading() {
        let v = Vehicle::from_kind(PlatformKind::Warthog);
        let start = VehicleState {
            yaw: 0.7,
            ..origin()
        };
        let s = v.step(start, 0.0, 1.0, 0.5);
        assert!((s.x - 0.5 * 0.7f64.cos()).abs() < 1e-12);
        assert!((s.y - 0.5 * 0.7f64.sin()).abs() < 1e-12);
        assert_eq!(s.yaw, 0.7);
        // Speed is clamped to [0, max_speed].
        let fast = v.step(origin(), 0.0, 100.0, 1.0);
        assert!((fast.x - v.max_speed).abs() < 1e-12);
        assert_eq!(v.step(origin(), 0.0, -1.0, 1.0), origin());
    }

    #[test]
    fn full_lock_drives_a_circle_of_the_turning_radius() {
        for kind in ALL_PLATFORMS {
            let v = Vehicle::from_kind(kind);
            let r = v.min_turning_radius_m;
            // Ask for far more curvature than it has: it turns at its limit, about (0, r).
            let mut s = origin();
            let dt = 0.01;
            let steps = (std::f64::consts::TAU * r / (v.max_speed * dt)).round() as usize;
            for _ in 0..steps {
                s = v.step(s, 50.0, v.max_speed, dt);
                let radius = (s.x * s.x + (s.y - r) * (s.y - r)).sqrt();
                assert!((radius - r).abs() < 1e-9, "{kind:?}: {radius} vs {r}");
            }
            // One full turn brings it back (to within a step).
            assert!(s.x.hypot(s.y) < v.max_speed * dt, "{kind:?}: {s:?}");
            // Right turns mirror left ones.
            let right = v.step(origin(), -50.0, v.max_speed, 0.1);
            let left = v.step(origin(), 50.0, v.max_speed, 0.1);
            assert!((right.y + left.y).abs() < 1e-12 && (right.yaw + left.yaw).abs() < 1e-12);
        }
    }

    #[test]
    fn angles_wrap_into_minus_pi_pi() {
        use std::f64::consts::PI;
        for a in [-7.0, -PI, -0.1, 0.0, 3.0, PI, 4.0, 20.0] {
            let w = wrap_angle(a);
            assert!(w > -PI - 1e-12 && w <= PI + 1e-12);
            let turns = (a - w) / std::f64::consts::TAU;
            assert!((turns - turns.round()).abs() < 1e-9, "{a} -> {w}");
        }
    }
}
