//! A learned skill: the DMP of every segment of a task cycle and the gripper action at
//! its end. Saved as JSON that round-trips floats exactly, with a format version.

use serde::{Deserialize, Serialize};

use crate::dmp::CartesianDmp;
use crate::error::{Error, Result};

/// Format version written into skill files.
pub const SKILL_FORMAT_VERSION: u32 = 1;

/// One segment of a skill.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SkillSegment {
    /// The segment's DMP (`None` while it has not been fitted).
    pub dmp: Option<CartesianDmp>,
    /// Gripper state commanded at the segment's end (true = closed).
    pub gripper_closed_at_end: bool,
}

/// All segments of a task cycle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Skill {
    /// [`SKILL_FORMAT_VERSION`].
    pub format_version: u32,
    /// Gripper state at the start of the cycle.
    pub gripper_closed_at_start: bool,
    /// Segments in task order.
    pub segments: Vec<SkillSegment>,
}

impl Skill {
    /// JSON text (floats round-trip exactly).
    #[must_use]
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).unwrap_or_default()
    }

    /// Parses and checks a skill file.
    pub fn from_json(text: &str) -> Result<Self> {
        let v: serde_json::Value = serde_json::from_str(text).map_err(|e| Error::SkillFormat {
            reason: format!("not valid JSON: {e}"),
        })?;
        let version = v.get("format_version").and_then(serde_json::Value::as_u64);
        if version != Some(u64::from(SKILL_FORMAT_VERSION)) {
            return Err(Error::SkillFormat {
                reason: format!(
                    "format_version is {version:?}, this progauto reads version {SKILL_FORMAT_VERSION}"
                ),
            });
        }
        let skill: Skill = serde_json::from_value(v).map_err(|e| Error::SkillFormat {
            reason: e.to_string(),
        })?;
        if skill.segments.is_empty() {
            return Err(Error::SkillFormat {
                reason: "the skill has no segments".into(),
            });
        }
        for seg in &skill.segments {
            if let Some(d) = &seg.dmp {
                d.check()?;
            }
        }
        Ok(skill)
    }
}
