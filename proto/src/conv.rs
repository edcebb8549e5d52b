//! Conversions between protocol values and their everyday forms, owned here once: scenarios to and from l2e-core's, scenario and role names, and f32 columns as little-endian bytes.

use std::str::FromStr;

use crate::v1::{Role, Scenario};
use crate::{Error, Result};

/// The scenario names used in configs and on the command line, with their
/// protocol values.
pub const SCENARIO_NAMES: [(&str, Scenario); 3] = [
    ("push-basic", Scenario::PushBasic),
    ("push-obstacle", Scenario::PushObstacle),
    ("maze", Scenario::Maze),
];

/// The name of a scenario ("push-basic", "push-obstacle" or "maze"); `None`
/// for [`Scenario::Unspecified`].
pub fn scenario_name(scenario: Scenario) -> Option<&'static str> {
    SCENARIO_NAMES
        .iter()
        .find(|(_, s)| *s == scenario)
        .map(|(name, _)| *name)
}

/// The scenario with the given name ("push-basic", "push-obstacle" or "maze").
pub fn scenario_from_name(name: &str) -> Result<Scenario> {
    SCENARIO_NAMES
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, s)| *s)
        .ok_or_else(|| Error::UnknownScenario {
            name: name.to_owned(),
        })
}

impl Scenario {
    /// The scenario's name ("push-basic", "push-obstacle" or "maze"); `None`
    /// for [`Scenario::Unspecified`].
    pub fn name(self) -> Option<&'static str> {
        scenario_name(self)
    }
}

impl From<l2e_core::Scenario> for Scenario {
    fn from(s: l2e_core::Scenario) -> Self {
        match s {
            l2e_core::Scenario::PushBasic => Scenario::PushBasic,
            l2e_core::Scenario::PushObstacle => Scenario::PushObstacle,
            l2e_core::Scenario::Maze => Scenario::Maze,
        }
    }
}

/// The core plan of a protocol plan: its states (`length` x `dim`) and its
/// intermediate box keyframes (the message lists every keyframe: start,
/// intermediate ones, corner, goal; the core plan keeps the intermediate ones).
pub fn core_plan(
    scenario: l2e_core::Scenario,
    message: &crate::v1::Plan,
) -> std::result::Result<l2e_core::Plan, l2e_core::Error> {
    let all: Vec<[f32; 2]> = message
        .keyframes
        .chunks_exact(2)
        .map(|c| [c[0], c[1]])
        .collect();
    let keyframes = if all.len() >= 3 {
        all[1..all.len() - 2].to_vec()
    } else {
        Vec::new()
    };
    l2e_core::Plan::new(scenario, message.states.clone(), message.dim as usize)?
        .with_keyframes(keyframes)
}

/// The core scenario of protocol value `value` (a message's `scenario`
/// field); unknown and unspecified values are [`Error::ScenarioValue`].
pub fn core_scenario(value: i32) -> Result<l2e_core::Scenario> {
    match Scenario::try_from(value) {
        Ok(Scenario::PushBasic) => Ok(l2e_core::Scenario::PushBasic),
        Ok(Scenario::PushObstacle) => Ok(l2e_core::Scenario::PushObstacle),
        Ok(Scenario::Maze) => Ok(l2e_core::Scenario::Maze),
        Ok(Scenario::Unspecified) | Err(_) => Err(Error::ScenarioValue { value }),
    }
}

impl FromStr for Scenario {
    type Err = Error;

    fn from_str(name: &str) -> Result<Self> {
        scenario_from_name(name)
    }
}

/// The role names used in logs and on the command line, with their protocol
/// values.
pub const ROLE_NAMES: [(&str, Role); 5] = [
    ("planner", Role::Planner),
    ("replay", Role::Replay),
    ("learner", Role::Learner),
    ("actor", Role::Actor),
    ("evaluator", Role::Evaluator),
];

/// The name of a role ("planner", "replay", "learner", "actor" or
/// "evaluator"); `None` for [`Role::Unspecified`].
pub fn role_name(role: Role) -> Option<&'static str> {
    ROLE_NAMES
        .iter()
        .find(|(_, r)| *r == role)
        .map(|(name, _)| *name)
}

/// The role with the given name.
pub fn role_from_name(name: &str) -> Result<Role> {
    ROLE_NAMES
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, r)| *r)
        .ok_or_else(|| Error::UnknownRole {
            name: name.to_owned(),
        })
}

impl Role {
    /// The role's name; `None` for [`Role::Unspecified`].
    pub fn name(self) -> Option<&'static str> {
        role_name(self)
    }
}

impl FromStr for Role {
    type Err = Error;

    fn from_str(name: &str) -> Result<Self> {
        role_from_name(name)
    }
}

/// Encodes f32 values as a little-endian byte column (4 bytes per value).
pub fn f32s_to_le_bytes(values: &[f32]) -> Vec<u8> {
    let mut bytes = Vec::with_capacity(values.len() * 4);
    extend_le_bytes(&mut bytes, values);
    bytes
}

/// Appends f32 values to a little-endian byte column, for building a column
/// row by row without intermediate vectors.
pub fn extend_le_bytes(bytes: &mut Vec<u8>, values: &[f32]) {
    bytes.reserve(values.len() * 4);
    for v in values {
        bytes.extend_from_slice(&v.to_le_bytes());
    }
}

/// Decodes a little-endian byte column into f32 values; fails when the length
/// is not a multiple of 4.
pub fn le_bytes_to_f32s(bytes: &[u8]) -> Result<Vec<f32>> {
    let chunks = bytes.chunks_exact(4);
    if !chunks.remainder().is_empty() {
        return Err(Error::BadByteLength { len: bytes.len() });
    }
    Ok(chunks
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn core_scenarios_round_trip_and_bad_values_are_named() {
        for s in l2e_core::Scenario::ALL {
            let wire = Scenario::from(s);
            assert_eq!(core_scenario(wire as i32).unwrap(), s);
            assert_eq!(wire.name(), Some(s.name()));
        }
        let e = core_scenario(0).unwrap_err().to_string();
        assert!(e.starts_with("unspecified (expected push-basic"), "{e}");
        let e = core_scenario(9).unwrap_err().to_string();
        assert!(e.starts_with("unknown value 9 ("), "{e}");
    }

    #[test]
    fn core_plans_keep_the_intermediate_keyframes() {
        let states: Vec<f32> = (0..4 * 6).map(|i| i as f32 * 0.01).collect();
        let mut message = crate::v1::Plan {
            length: 4,
            dim: 6,
            states: states.clone(),
            ..Default::default()
        };
        let plan = core_plan(l2e_core::Scenario::PushBasic, &message).unwrap();
        assert_eq!(
            (plan.len(), plan.dim(), plan.as_slice()),
            (4, 6, &states[..])
        );
        // start, one intermediate keyframe, corner, goal
        message.keyframes = vec![0.0, 0.0, 0.5, -0.5, 0.5, 0.5, 1.0, 0.5];
        let plan = core_plan(l2e_core::Scenario::PushObstacle, &message).unwrap();
        assert_eq!(plan.keyframes(), &[[0.5, -0.5]]);
        message.dim = 5;
        assert!(core_plan(l2e_core::Scenario::PushBasic, &message).is_err());
    }

    #[test]
    fn scenario_names_round_trip() {
        for (name, scenario) in SCENARIO_NAMES {
            assert_eq!(scenario_name(scenario), Some(name));
            assert_eq!(scenario_from_name(name), Ok(scenario));
            assert_eq!(name.parse::<Scenario>(), Ok(scenario));
            assert_eq!(scenario.name(), Some(name));
        }
        assert_eq!(scenario_name(Scenario::Unspecified), None);
    }

    #[test]
    fn unknown_scenario_is_an_error() {
        let err = scenario_from_name("PUSH_BASIC").unwrap_err();
        assert_eq!(
            err,
            Error::UnknownScenario {
                name: "PUSH_BASIC".into()
            }
        );
        let msg = err.to_string();
        assert!(msg.starts_with("unknown scenario \"PUSH_BASIC\""), "{msg}");
        assert!(!msg.ends_with('.'));
        assert!("".parse::<Scenario>().is_err());
    }

    #[test]
    fn role_names_round_trip() {
        for (name, role) in ROLE_NAMES {
            assert_eq!(role_name(role), Some(name));
            assert_eq!(name.parse::<Role>(), Ok(role));
        }
        assert_eq!(Role::Unspecified.name(), None);
        assert!(matches!(
            role_from_name("shard"),
            Err(Error::UnknownRole { .. })
        ));
    }

    #[test]
    fn f32_bytes_round_trip() {
        let values = [
            0.0,
            -0.0,
            1.5,
            -3.25e-7,
            f32::MAX,
            f32::MIN_POSITIVE,
            f32::INFINITY,
            f32::NEG_INFINITY,
        ];
        let bytes = f32s_to_le_bytes(&values);
        assert_eq!(bytes.len(), values.len() * 4);
        let back = le_bytes_to_f32s(&bytes).unwrap();
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&back), bits(&values));

        let nan = le_bytes_to_f32s(&f32s_to_le_bytes(&[f32::NAN])).unwrap();
        assert!(nan[0].is_nan());
        assert!(le_bytes_to_f32s(&[]).unwrap().is_empty());
    }

    #[test]
    fn f32_bytes_are_little_endian() {
        assert_eq!(f32s_to_le_bytes(&[1.0]), vec![0x00, 0x00, 0x80, 0x3f]);
        assert_eq!(
            le_bytes_to_f32s(&[0x00, 0x00, 0x80, 0x3f, 0x00, 0x00, 0x00, 0xc0]).unwrap(),
            vec![1.0, -2.0]
        );
        let mut col = f32s_to_le_bytes(&[1.0]);
        extend_le_bytes(&mut col, &[-2.0, 0.5]);
        assert_eq!(le_bytes_to_f32s(&col).unwrap(), vec![1.0, -2.0, 0.5]);
    }

    #[test]
    fn f32_bytes_reject_bad_lengths() {
        for len in [1, 2, 3, 5, 7, 4001] {
            let bytes = vec![0u8; len];
            assert_eq!(le_bytes_to_f32s(&bytes), Err(Error::BadByteLength { len }));
        }
        let msg = Error::BadByteLength { len: 7 }.to_string();
        assert_eq!(msg, "f32 column of 7 bytes is not a multiple of 4");
    }
}
