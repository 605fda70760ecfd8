//! Lighting and weather: sun direction and intensity (day, dusk, dark with headlight) and fog.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// Named lighting presets, as in ORFD's light levels.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Lighting {
    /// High sun, bright sky.
    Day,
    /// Low orange sun, dim sky.
    Dusk,
    /// Night: faint sky, the vehicle's headlight.
    Dark,
}

impl Lighting {
    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Lighting::Day => "day",
            Lighting::Dusk => "dusk",
            Lighting::Dark => "dark",
        }
    }

    /// Parse a command-line name.
    pub fn from_name(name: &str) -> Option<Self> {
        [Lighting::Day, Lighting::Dusk, Lighting::Dark]
            .into_iter()
            .find(|l| l.name() == name)
    }
}

/// Everything the renderer needs to know about light and air.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Conditions {
    /// Sun azimuth, degrees counter-clockwise from east.
    pub sun_azimuth_deg: f32,
    /// Sun elevation above the horizon, degrees.
    pub sun_elevation_deg: f32,
    /// Direct sunlight strength.
    pub sun_intensity: f32,
    /// Sunlight colour (linear RGB).
    pub sun_colour: [f32; 3],
    /// Sky colour at the zenith (linear RGB, also the ambient light colour).
    pub sky_zenith: [f32; 3],
    /// Sky colour at the horizon.
    pub sky_horizon: [f32; 3],
    /// Strength of the ambient sky light.
    pub ambient: f32,
    /// Headlight strength (0 = off).
    pub headlight: f32,
    /// Fog extinction per metre (0.003 is clear air haze; 0.05 thick fog).
    pub fog_density: f32,
}

impl Conditions {
    /// A preset lighting with `fog` added to the clear-air haze.
    pub fn preset(lighting: Lighting, fog: f32) -> Self {
        let haze = 0.004;
        match lighting {
            Lighting::Day => Conditions {
                sun_azimuth_deg: 135.0,
                sun_elevation_deg: 50.0,
                sun_intensity: 2.0,
                sun_colour: [1.0, 0.96, 0.88],
                sky_zenith: [0.25, 0.42, 0.85],
                sky_horizon: [0.70, 0.78, 0.90],
                ambient: 0.9,
                headlight: 0.0,
                fog_density: haze + fog,
            },
            Lighting::Dusk => Conditions {
                sun_azimuth_deg: 200.0,
                sun_elevation_deg: 7.0,
                sun_intensity: 1.6,
                sun_colour: [1.0, 0.55, 0.25],
                sky_zenith: [0.18, 0.22, 0.45],
                sky_horizon: [0.85, 0.55, 0.35],
                ambient: 0.45,
                headlight: 0.0,
                fog_density: haze + fog,
            },
            Lighting::Dark => Conditions {
                sun_azimuth_deg: 0.0,
                sun_elevation_deg: -20.0,
                sun_intensity: 0.0,
                sun_colour: [0.0; 3],
                sky_zenith: [0.02, 0.025, 0.05],
                sky_horizon: [0.04, 0.045, 0.07],
                ambient: 0.12,
                headlight: 9.0,
                fog_density: haze + fog,
            },
        }
    }

    /// Unit vector towards the sun (world frame).
    pub fn sun_direction(&self) -> Vector3<f32> {
        let (az, el) = (
            self.sun_azimuth_deg.to_radians(),
            self.sun_elevation_deg.to_radians(),
        );
        Vector3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin())
    }

    /// Sky radiance seen along unit direction `d`.
    pub fn sky(&self, d: &Vector3<f32>) -> [f32; 3] {
        let up = d.z.max(0.0).sqrt();
        let glow = d.dot(&self.sun_direction()).max(0.0).powi(48) * self.sun_intensity * 0.6;
        let mut c = [0.0; 3];
        for (k, v) in c.iter_mut().enumerate() {
            *v = self.sky_horizon[k]
                + (self.sky_zenith[k] - self.sky_horizon[k]) * up
                + glow * self.sun_colour[k];
        }
        c
    }
}
