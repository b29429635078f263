//! hacesak's tasks, one file each, and a registry by name.
//!
//! | name | file | what |
//! |---|---|---|
//! | `pendulum` | [`pendulum`] | HAC's inverted pendulum, integrated natively |
//! | `point-four-rooms` | [`point_four_rooms`] | a point mass in the Ant Four Rooms wall layout |

use std::sync::Arc;

use hacesak_env::{EnvError, Task};

pub mod pendulum;
pub mod point_four_rooms;

/// Names and one-line descriptions of every registered task.
pub fn list() -> Vec<(&'static str, &'static str)> {
    vec![(pendulum::NAME, pendulum::DESCRIPTION), (point_four_rooms::NAME, point_four_rooms::DESCRIPTION)]
}

/// Makes a task by its registry name.
pub fn make(name: &str) -> Result<Arc<dyn Task>, EnvError> {
    match name {
        pendulum::NAME => Ok(Arc::new(pendulum::Pendulum::new())),
        point_four_rooms::NAME => Ok(Arc::new(point_four_rooms::PointFourRooms::new())),
        other => Err(EnvError::InvalidParam {
            key: "env".into(),
            msg: format!(
                "unknown task `{other}`; known tasks: {}",
                list().iter().map(|(n, _)| *n).collect::<Vec<_>>().join(", ")
            ),
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_listed_task_builds_with_a_valid_spec() {
        for (name, _) in list() {
            let t = make(name).unwrap();
            assert_eq!(t.spec().name, name);
            t.spec().validate().unwrap();
        }
    }

    #[test]
    fn unknown_task_is_a_clear_error() {
        let e = make("nope").err().unwrap().to_string();
        assert!(e.contains("unknown task `nope`") && e.contains("pendulum"), "{e}");
    }
}
