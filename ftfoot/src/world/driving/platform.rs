//! Robot platforms as data: size, slope and step limits, clearance and the classes they cross.

use crate::world::terrain::classes::Class;
use serde::{Deserialize, Serialize};

/// Which preset platform.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PlatformKind {
    /// Clearpath Warthog-like UGV (RELLIS-3D's robot): pushes through reeds, wades mud.
    Warthog,
    /// ATV-like platform: crosses rubble and reeds, but bogs down in deep mud.
    Atv,
    /// Jackal-like small UGV: crosses neither rubble nor reeds, nor water.
    Small,
}

/// Every preset, in a fixed order (used for per-platform outputs).
pub const ALL_PLATFORMS: [PlatformKind; 3] = [
    PlatformKind::Warthog,
    PlatformKind::Atv,
    PlatformKind::Small,
];

impl PlatformKind {
    /// Lower-case name as used on the command line and in file names.
    pub fn name(self) -> &'static str {
        match self {
            PlatformKind::Warthog => "warthog",
            PlatformKind::Atv => "atv",
            PlatformKind::Small => "small",
        }
    }

    /// Parse a command-line name.
    pub fn from_name(name: &str) -> Option<Self> {
        ALL_PLATFORMS.iter().copied().find(|p| p.name() == name)
    }

    /// The preset's parameters.
    pub fn platform(self) -> Platform {
        use Class::*;
        match self {
            PlatformKind::Warthog => Platform {
                kind: self,
                width: 1.38,
                length: 1.52,
                max_slope_deg: 25.0,
                max_step: 0.20,
                ground_clearance: 0.25,
                speed: 1.5,
                crosses: vec![Dirt, Grass, Gravel, Puddle, Mud, Reeds],
            },
            PlatformKind::Atv => Platform {
                kind: self,
                width: 1.20,
                length: 2.00,
                max_slope_deg: 30.0,
                max_step: 0.25,
                ground_clearance: 0.28,
                speed: 2.0,
                crosses: vec![Dirt, Grass, Gravel, Puddle, Rubble, Reeds],
            },
            PlatformKind::Small => Platform {
                kind: self,
                width: 0.43,
                length: 0.51,
                max_slope_deg: 20.0,
                max_step: 0.07,
                ground_clearance: 0.065,
                speed: 1.0,
                crosses: vec![Dirt, Grass, Gravel],
            },
        }
    }
}

/// A platform's physical limits.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Platform {
    /// Which preset this is.
    pub kind: PlatformKind,
    /// Track width, metres.
    pub width: f32,
    /// Wheelbase length, metres.
    pub length: f32,
    /// Steepest slope over its footprint it can climb, degrees.
    pub max_slope_deg: f32,
    /// Highest step a wheel can climb, metres.
    pub max_step: f32,
    /// Belly clearance: how far the ground may rise above the footprint's mean plane, metres.
    pub ground_clearance: f32,
    /// Cruise speed when driving routes, m/s.
    pub speed: f32,
    /// Surface classes it can drive on or through.
    pub crosses: Vec<Class>,
}

impl Platform {
    /// Whether it can drive on or through `class`.
    pub fn can_cross(&self, class: Class) -> bool {
        self.crosses.contains(&class)
    }

    /// Radius of the disc that contains its footprint, metres.
    pub fn footprint_radius(&self) -> f32 {
        0.5 * (self.width * self.width + self.length * self.length).sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_differ_where_the_issue_says() {
        let w = PlatformKind::Warthog.platform();
        let a = PlatformKind::Atv.platform();
        let s = PlatformKind::Small.platform();
        assert!(a.can_cross(Class::Rubble) && a.can_cross(Class::Reeds));
        assert!(!s.can_cross(Class::Rubble) && !s.can_cross(Class::Reeds));
        assert!(w.can_cross(Class::Mud) && !a.can_cross(Class::Mud));
        for p in [&w, &a, &s] {
            assert!(!p.can_cross(Class::Rock) && !p.can_cross(Class::Tree));
            assert!(!p.can_cross(Class::Bush) && p.can_cross(Class::Dirt));
        }
        for p in ALL_PLATFORMS {
            assert_eq!(PlatformKind::from_name(p.name()), Some(p));
        }
    }
}
