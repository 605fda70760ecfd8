//! Semantic classes of the world: RELLIS-3D ids where RELLIS has the class, new ids >= 35
//! where it does not, each with its appearance, geometry and penetrability.

use serde::{Deserialize, Serialize};

/// A surface or object class. The discriminant is the id written to class images.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
#[repr(u8)]
pub enum Class {
    /// No surface within range (off the map).
    Void = 0,
    /// Dirt trail (RELLIS dirt).
    Dirt = 1,
    /// Short grass (RELLIS grass).
    Grass = 3,
    /// Tree trunk and canopy (RELLIS tree).
    Tree = 4,
    /// Deep water: a pond no platform can ford (RELLIS water).
    Water = 6,
    /// Sky (RELLIS sky).
    Sky = 7,
    /// Fallen log: a solid trunk lying on the ground (RELLIS log).
    Log = 15,
    /// Bush (RELLIS bush).
    Bush = 19,
    /// Shallow puddle: flat, reflective water (RELLIS puddle).
    Puddle = 31,
    /// Deep mud: flat, dark and glossy (RELLIS mud).
    Mud = 33,
    /// Gravel / rubble: rough loose stones (RELLIS rubble).
    Rubble = 34,
    /// Tall grass and reeds: tall but penetrable. Not in RELLIS.
    Reeds = 35,
    /// Rock: a solid obstacle. Not in RELLIS.
    Rock = 36,
    /// Fine gravel: flat, light and speckled, passable for every platform. Not in RELLIS.
    Gravel = 37,
}

/// Every class, in id order.
pub const ALL_CLASSES: [Class; 14] = [
    Class::Void,
    Class::Dirt,
    Class::Grass,
    Class::Tree,
    Class::Water,
    Class::Sky,
    Class::Log,
    Class::Bush,
    Class::Puddle,
    Class::Mud,
    Class::Rubble,
    Class::Reeds,
    Class::Rock,
    Class::Gravel,
];

/// How a class looks to the camera and the LiDAR.
#[derive(Clone, Copy, Debug)]
pub struct Appearance {
    /// Linear RGB albedo in [0, 1].
    pub albedo: [f32; 3],
    /// Relative strength of the texture noise (0 = flat colour).
    pub texture: f32,
    /// Texture grain, metres (the size of a blade, pebble or leaf).
    pub grain: f32,
    /// 0 = mirror-like (water), 1 = fully diffuse.
    pub roughness: f32,
    /// LiDAR reflectivity in [0, 1].
    pub reflectivity: f32,
}

impl Class {
    /// The class with this id, if any.
    pub fn from_id(id: u8) -> Option<Class> {
        ALL_CLASSES.iter().copied().find(|c| *c as u8 == id)
    }

    /// Human-readable name, used in file names and documentation.
    pub fn name(self) -> &'static str {
        match self {
            Class::Void => "void",
            Class::Dirt => "dirt",
            Class::Grass => "grass",
            Class::Tree => "tree",
            Class::Water => "water",
            Class::Log => "log",
            Class::Sky => "sky",
            Class::Bush => "bush",
            Class::Puddle => "puddle",
            Class::Mud => "mud",
            Class::Rubble => "rubble",
            Class::Reeds => "reeds",
            Class::Rock => "rock",
            Class::Gravel => "gravel",
        }
    }

    /// RELLIS-3D palette colour (RGB) for colour renderings of class images.
    pub fn palette(self) -> [u8; 3] {
        match self {
            Class::Void => [0, 0, 0],
            Class::Dirt => [108, 64, 20],
            Class::Grass => [0, 102, 0],
            Class::Tree => [0, 255, 0],
            Class::Water => [0, 128, 255],
            Class::Log => [102, 0, 0],
            Class::Sky => [0, 0, 255],
            Class::Bush => [255, 153, 204],
            Class::Puddle => [134, 255, 239],
            Class::Mud => [99, 66, 34],
            Class::Rubble => [110, 22, 138],
            Class::Reeds => [200, 200, 60],
            Class::Rock => [140, 140, 140],
            Class::Gravel => [200, 190, 160],
        }
    }

    /// Appearance parameters.
    pub fn appearance(self) -> Appearance {
        let a = |albedo, texture, grain, roughness, reflectivity| Appearance {
            albedo,
            texture,
            grain,
            roughness,
            reflectivity,
        };
        match self {
            Class::Void | Class::Sky => a([0.0; 3], 0.0, 1.0, 1.0, 0.0),
            Class::Dirt => a([0.36, 0.25, 0.15], 0.25, 0.04, 1.0, 0.35),
            Class::Grass => a([0.13, 0.30, 0.07], 0.45, 0.03, 1.0, 0.45),
            Class::Tree => a([0.10, 0.22, 0.06], 0.55, 0.15, 1.0, 0.40),
            Class::Bush => a([0.17, 0.24, 0.08], 0.55, 0.08, 1.0, 0.40),
            Class::Log => a([0.20, 0.14, 0.09], 0.50, 0.06, 1.0, 0.35),
            Class::Water => a([0.03, 0.06, 0.08], 0.03, 0.8, 0.03, 0.02),
            Class::Gravel => a([0.55, 0.52, 0.46], 0.55, 0.02, 1.0, 0.60),
            Class::Puddle => a([0.10, 0.11, 0.10], 0.05, 0.5, 0.05, 0.05),
            Class::Mud => a([0.16, 0.11, 0.07], 0.15, 0.10, 0.35, 0.15),
            Class::Rubble => a([0.42, 0.40, 0.37], 0.70, 0.06, 1.0, 0.55),
            Class::Reeds => a([0.50, 0.45, 0.20], 0.60, 0.02, 1.0, 0.30),
            Class::Rock => a([0.38, 0.37, 0.35], 0.35, 0.20, 1.0, 0.60),
        }
    }

    /// Standing water or mud: no obstacle or tree is placed there.
    pub fn is_wet(self) -> bool {
        matches!(self, Class::Puddle | Class::Mud | Class::Water)
    }

    /// Whether LiDAR beams and vehicles can pass through its visible surface to the ground
    /// below (tall grass and reeds bend over).
    pub fn penetrable(self) -> bool {
        self == Class::Reeds
    }

    /// Typical vertical extent above the ground, metres (for documentation and the LiDAR).
    pub fn vertical_extent(self) -> f32 {
        match self {
            Class::Reeds => 1.3,
            Class::Bush => 1.0,
            Class::Rock => 0.6,
            Class::Log => 0.5,
            Class::Gravel => 0.02,
            Class::Tree => 8.0,
            Class::Rubble => 0.12,
            Class::Grass => 0.05,
            _ => 0.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_round_trip_and_are_unique() {
        for c in ALL_CLASSES {
            assert_eq!(Class::from_id(c as u8), Some(c));
        }
        assert_eq!(Class::from_id(2), None);
        assert_eq!(Class::Log as u8, 15);
        let mut names: Vec<_> = ALL_CLASSES.iter().map(|c| c.name()).collect();
        names.dedup();
        assert_eq!(names.len(), ALL_CLASSES.len());
    }

    #[test]
    fn flat_hazards_look_different_from_drivable_ground() {
        // Mud and puddles are flat like dirt; only appearance separates them.
        let dist = |a: Class, b: Class| {
            let (x, y) = (a.appearance().albedo, b.appearance().albedo);
            (0..3).map(|k| (x[k] - y[k]).abs()).sum::<f32>()
        };
        assert!(dist(Class::Mud, Class::Dirt) > 0.2);
        assert!(dist(Class::Puddle, Class::Dirt) > 0.2);
        assert!(Class::Puddle.appearance().roughness < 0.5);
    }
}
