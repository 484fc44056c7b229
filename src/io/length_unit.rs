//! Length units of mocap files and their inference from a rest-pose height.

use serde::{Deserialize, Serialize};

/// A length unit a motion file may use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LengthUnit {
    M,
    Cm,
    Mm,
    Inch,
}

impl LengthUnit {
    pub fn metres_per_unit(self) -> f64 {
        match self {
            LengthUnit::M => 1.0,
            LengthUnit::Cm => 0.01,
            LengthUnit::Mm => 0.001,
            LengthUnit::Inch => 0.0254,
        }
    }

    /// The unit under which a human rest-pose height `h` (file units) is 0.8–2.5 m, if exactly one fits.
    pub fn infer_from_height(h: f64) -> Option<LengthUnit> {
        let fits: Vec<LengthUnit> = [LengthUnit::M, LengthUnit::Cm, LengthUnit::Mm, LengthUnit::Inch]
            .into_iter()
            .filter(|u| (0.8..=2.5).contains(&(h * u.metres_per_unit())))
            .collect();
        if fits.len() == 1 { Some(fits[0]) } else if fits.contains(&LengthUnit::Cm) { Some(LengthUnit::Cm) } else { None }
    }
}
