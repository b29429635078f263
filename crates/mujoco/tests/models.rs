//! The shipped models load and behave plausibly; users' models are checked by joint and actuator names; batched
//! stepping gives the same states for any thread count.

use std::sync::Arc;

use hacesak_env::{BatchEnv, Env, Task, make_rng};
use hacesak_mujoco::{MjTask, MujocoError, Robot, ant::Ant, ur5::Ur5Reacher};

fn file(name: &str, text: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("hacesak-models-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn err_of<R: Robot>(robot: R, name: &str, text: &str) -> String {
    match MjTask::from_file(robot, &file(name, text)) {
        Ok(_) => panic!("{name} was accepted"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn a_users_copy_of_the_shipped_model_loads_with_the_same_layout() {
    let ant = Ant::four_rooms();
    let shipped = MjTask::new(ant.clone()).unwrap();
    let user = MjTask::from_file(ant.clone(), &file("copy.xml", ant.model_xml())).unwrap();
    assert_eq!(shipped.layout(), user.layout());
    assert!(user.origin().ends_with("copy.xml"));
}

#[test]
fn joints_and_actuators_are_found_by_name_whatever_their_order() {
    // Reverse the order of the actuator lines: action j must still drive the same joint.
    let ant = Ant::reacher();
    let xml = ant.model_xml();
    let start = xml.find("    <motor").unwrap();
    let end = xml.find("  </actuator>").unwrap();
    let mut lines: Vec<&str> = xml[start..end].lines().collect();
    lines.reverse();
    let swapped = format!("{}{}\n{}", &xml[..start], lines.join("\n"), &xml[end..]);
    let a = MjTask::new(ant.clone()).unwrap();
    let b = MjTask::from_file(ant, &file("reversed.xml", &swapped)).unwrap();
    let n = a.layout().actuators.len();
    assert!(a.layout().actuators.iter().zip(&b.layout().actuators).all(|(x, y)| *y == n - 1 - *x));
    // Same states for the same actions.
    let (mut ea, mut eb) = (a.env(), b.env());
    let (mut sa, mut sb, mut g) = (vec![0.0; 29], vec![0.0; 29], vec![0.0; 3]);
    ea.reset(&mut make_rng(1, 0, 0), true, &mut sa, &mut g);
    eb.reset(&mut make_rng(1, 0, 0), true, &mut sb, &mut g);
    for k in 0..20 {
        let act: Vec<f32> = (0..8).map(|j| ((k * 8 + j) as f32 * 0.37).sin()).collect();
        ea.step(&act, &mut sa);
        eb.step(&act, &mut sb);
    }
    assert_eq!(sa, sb);
}

#[test]
fn bad_models_are_clear_errors() {
    let ant = Ant::four_rooms();
    let xml = ant.model_xml();
    let e = MjTask::from_file(ant.clone(), std::path::Path::new("/nonexistent/ant.xml")).err().unwrap().to_string();
    assert!(e.contains("/nonexistent/ant.xml") && e.contains("no such file"), "{e}");
    let e = err_of(ant.clone(), "broken.xml", &xml[..xml.len() / 2]);
    assert!(e.starts_with("model ") && e.contains("broken.xml"), "{e}");
    let e = err_of(
        ant.clone(),
        "renamed.xml",
        &xml.replace("name=\"hip_3\"", "name=\"hip_three\"").replace("joint=\"hip_3\"", "joint=\"hip_three\""),
    );
    assert!(e.contains("no joint named `hip_3`") && e.contains("ant-four-rooms"), "{e}");
    let no_motor = xml.lines().filter(|l| !l.contains("joint=\"ankle_2\"")).collect::<Vec<_>>().join("\n");
    let e = err_of(ant.clone(), "no-motor.xml", &no_motor);
    assert!(e.contains("7 actuators, the task needs 8"), "{e}");
    // An extra degree of freedom: a free-floating box.
    let extra = xml.replace(
        "  </worldbody>",
        "    <body name=\"crate\" pos=\"3 3 1\"><freejoint/><geom type=\"box\" size=\".2 .2 .2\"/></body>\n  </worldbody>",
    );
    let e = err_of(ant.clone(), "extra.xml", &extra);
    assert!(e.contains("nq = 22") && e.contains("nq = 15"), "{e}");
    // A hinge where a free joint belongs.
    let e = err_of(Ur5Reacher, "ant-for-ur5.xml", xml);
    assert!(e.contains("no joint named `shoulder_pan_joint`"), "{e}");
    let slide = Ur5Reacher.model_xml().replace(
        "<joint name=\"elbow_joint\" axis=\"0 1 0\"/>",
        "<joint name=\"elbow_joint\" type=\"slide\" axis=\"0 1 0\"/>",
    );
    let e = err_of(Ur5Reacher, "slide.xml", &slide);
    assert!(e.contains("joint `elbow_joint`") && e.contains("Hinge"), "{e}");
    assert!(matches!(MjTask::from_file(Ur5Reacher, &file("s.xml", &slide)), Err(MujocoError::Mismatch { .. })));
    // A folder or a device where a file is expected says so (it said "no such file").
    let dir = std::env::temp_dir();
    let e = MjTask::from_file(ant.clone(), &dir).err().unwrap().to_string();
    assert!(e.contains("is a folder"), "{e}");
    let e = MjTask::from_file(ant.clone(), std::path::Path::new("/dev/null")).err().unwrap().to_string();
    assert!(e.contains("not a regular file"), "{e}");
}

/// Simulation options every task relies on are checked on the compiled model: a NaN time step used to be
/// accepted and stepped to NaN with a flood of MuJoCo warnings.
#[test]
fn models_with_unusable_simulation_options_are_refused() {
    let ant = Ant::reacher();
    let xml = ant.model_xml();
    assert!(xml.contains("<option timestep=\"0.02\""), "the shipped model sets its time step");
    for (bad, key) in [
        ("timestep=\"nan\"", "timestep"),
        ("timestep=\"0\"", "timestep"),
        ("timestep=\"-0.01\"", "timestep"),
        ("timestep=\"inf\"", "timestep"),
        ("timestep=\"0.02\" gravity=\"0 0 nan\"", "gravity"),
        ("timestep=\"0.02\" density=\"-1\"", "density"),
        ("timestep=\"0.02\" iterations=\"0\"", "iterations"),
    ] {
        let text = xml.replacen("timestep=\"0.02\"", bad, 1);
        match MjTask::from_file(ant.clone(), &file("options.xml", &text)) {
            Ok(_) => panic!("{bad} was accepted"),
            // MuJoCo's own parser may refuse some of these first; either way the model is not used.
            Err(e) => {
                let e = e.to_string();
                assert!(e.contains(key) || e.contains("options.xml"), "{bad}: {e}");
            }
        }
    }
    let e = err_of(ant.clone(), "nan-step.xml", &xml.replacen("timestep=\"0.02\"", "timestep=\"nan\"", 1));
    assert!(e.contains("timestep = NaN"), "{e}");
}

#[test]
fn the_ant_stands_still_without_control_and_walks_with_it() {
    let task = MjTask::new(Ant::reacher()).unwrap();
    let mut env = task.env();
    let (mut s, mut g) = (vec![0.0; 29], vec![0.0; 3]);
    env.reset(&mut make_rng(5, 0, 0), true, &mut s, &mut g);
    let start = (s[0], s[1]);
    for _ in 0..100 {
        env.step(&[0.0; 8], &mut s);
    }
    assert!((0.3..0.8).contains(&s[2]), "torso height {}", s[2]);
    assert!((s[0] - start.0).abs() < 0.1 && (s[1] - start.1).abs() < 0.1, "drifted: {s:?}");
    // 0.3 s per action: 100 actions are 30 s of simulated time.
    assert!((env.time() - (100.0 * 0.3 + 0.02)).abs() < 1e-9, "{}", env.time());
    let mut far = 0.0f32;
    for k in 0..300 {
        let act: Vec<f32> = (0..8).map(|j| ((k as f32) * 0.9 + j as f32 * 1.7).sin()).collect();
        env.step(&act, &mut s);
        far = far.max(((s[0] - start.0).powi(2) + (s[1] - start.1).powi(2)).sqrt());
    }
    assert!(far > 0.3, "the ant did not move: {far}");
}

/// Mean torso speed and mean torso height of an ant driven by random commands (a new uniform command every 5
/// actions), over `episodes` episodes of `actions` actions from the task's own start states.
fn random_walk(robot: Ant, episodes: usize, actions: usize) -> (f64, f64) {
    use rand::RngExt;
    let task = MjTask::new(robot).unwrap();
    let mut env = task.env();
    let (mut s, mut g) = (vec![0.0; 29], vec![0.0; 3]);
    let (mut rng, mut cmd) = (make_rng(1, 2, 3), [0.0f32; 8]);
    let (mut speed, mut z) = (0.0f64, 0.0f64);
    for e in 0..episodes {
        env.reset(&mut make_rng(3, 5, e as u64), true, &mut s, &mut g);
        for k in 0..actions {
            if k % 5 == 0 {
                cmd.iter_mut().for_each(|c| *c = rng.random_range(-1.0..1.0));
            }
            env.step(&cmd, &mut s);
            speed += f64::from(s[15].hypot(s[16]));
            z += f64::from(s[2]);
        }
    }
    let n = (episodes * actions) as f64;
    (speed / n, z / n)
}

#[test]
fn random_commands_move_the_ant_alike_in_both_arenas() {
    // The two models differ only in the walls and the gear (16 against 15): far from the walls, the same random
    // commands should move the ant about as fast and hold it about as high. A broken four-room model (a stuck
    // contact, a wrong joint) would show here. Measured: 0.227 and 0.222 m/s.
    let (v_reacher, z_reacher) = random_walk(Ant::reacher(), 6, 150);
    let (v_rooms, z_rooms) = random_walk(Ant::four_rooms(), 6, 150);
    eprintln!(
        "random commands: reacher {v_reacher:.3} m/s at z {z_reacher:.3}, four rooms {v_rooms:.3} m/s at z {z_rooms:.3}"
    );
    assert!(v_reacher > 0.1, "the ant hardly moves: {v_reacher}");
    assert!((v_rooms / v_reacher - 1.0).abs() < 0.2, "speeds {v_reacher} vs {v_rooms}");
    assert!((z_rooms - z_reacher).abs() < 0.05, "heights {z_reacher} vs {z_rooms}");
}

#[test]
fn the_ur5_servos_follow_their_velocity_targets() {
    let task = MjTask::new(Ur5Reacher).unwrap();
    let mut env = task.env();
    let (mut s, mut g) = (vec![0.0; 6], vec![0.0; 3]);
    env.reset(&mut make_rng(2, 0, 0), true, &mut s, &mut g);
    let (pan0, lift0) = (s[0], s[1]);
    for _ in 0..20 {
        env.step(&[1.0, -5.0, 0.0], &mut s);
    }
    // Lifting at full command raises the arm (negative lift is up) ...
    assert!(s[1] < lift0 - 0.2, "lift {lift0} -> {}", s[1]);
    // ... and force = 10 (ctrl − qvel) against the joint damping 10 qvel settles the pan at ctrl / 2.
    assert!((s[3] - 0.5).abs() < 0.05, "pan velocity {}", s[3]);
    assert!(s[0] - pan0 > 0.2, "pan did not turn: {} -> {}", pan0, s[0]);
    // Without control the arm sags under gravity (the servo holds no position) until it rests on the floor.
    let mut idle = task.env();
    idle.reset(&mut make_rng(2, 0, 0), true, &mut s, &mut g);
    for _ in 0..50 {
        idle.step(&[0.0; 3], &mut s);
    }
    assert!(s[1] > lift0 + 0.05 && s[4].abs() < 0.05, "lift {lift0} -> {}, velocity {}", s[1], s[4]);
}

#[test]
fn batched_stepping_is_identical_for_any_thread_count() {
    let task: Arc<dyn Task> = Arc::new(MjTask::new(Ant::four_rooms()).unwrap());
    assert!(task.parallel_step());
    let run = |threads: usize| {
        let mut b = BatchEnv::new(task.clone(), 4, 11, 0, threads).unwrap();
        for i in 0..4 {
            b.reset(i, true);
        }
        for k in 0..10 {
            let acts: Vec<f32> = (0..32).map(|j| ((k * 32 + j) as f32 * 0.61).cos()).collect();
            b.step(&acts);
        }
        b.states().to_vec()
    };
    let one = run(1);
    assert_eq!(one, run(2));
    assert_eq!(one, run(4));
}

#[test]
fn the_four_rooms_walls_in_the_model_are_the_documented_ones() {
    use hacesak_mujoco::ant::FOUR_ROOMS_WALLS;
    let task = MjTask::new(Ant::four_rooms()).unwrap();
    let m = task.model();
    let mut boxes: Vec<(f32, f32, f32, f32)> = Vec::new();
    for name in ["center_vertical", "center_horizontal", "stub_east", "stub_west", "stub_north", "stub_south"] {
        let id = m.name_to_id(mujoco_rs::wrappers::mj_model::MjtObjBase::mjOBJ_GEOM, name).unwrap();
        let (p, h) = (m.geom_pos()[id], m.geom_size()[id]);
        boxes.push(((p[0] - h[0]) as f32, (p[0] + h[0]) as f32, (p[1] - h[1]) as f32, (p[1] + h[1]) as f32));
        assert!((p[2] - 1.0).abs() < 1e-9 && (h[2] - 1.0).abs() < 1e-9, "{name}: walls are 2 high");
    }
    assert_eq!(boxes, FOUR_ROOMS_WALLS.to_vec());
    // Outer walls: the interior is ±8.
    let id = m.name_to_id(mujoco_rs::wrappers::mj_model::MjtObjBase::mjOBJ_GEOM, "wall_east").unwrap();
    assert!((m.geom_pos()[id][0] - m.geom_size()[id][0] - 8.0).abs() < 1e-9);
}
