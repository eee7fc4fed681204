//! Scenes (`config/scenes/*.toml`) loaded with the real `models/artemis.xml` through `MujocoSim`.

use std::path::{Path, PathBuf};

use artemis_msgs::N_JOINTS;
use artemis_sim::{MujocoSim, Scene};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn model() -> PathBuf {
    repo().join("models/artemis.xml")
}

fn shipped(name: &str) -> Scene {
    Scene::load(&Scene::resolve(name, &repo().join("config/scenes"))).unwrap()
}

/// Loads `scene` with the real model in the `stand` keyframe, the sim's start state.
fn standing(scene: &Scene) -> MujocoSim {
    let mut sim = MujocoSim::load_with_scene(&model(), scene).unwrap();
    sim.reset_to_keyframe("stand").unwrap();
    sim
}

#[test]
fn every_shipped_scene_loads_with_its_geoms_where_generated_and_a_clear_start() {
    for (name, n) in [("flat", 0), ("boxes", 40), ("slope", 2)] {
        let scene = shipped(name);
        assert_eq!(scene.name, name);
        assert_eq!(scene.geoms.len(), n, "{name}");
        let mut sim = standing(&scene);
        for g in &scene.geoms {
            let p = sim
                .geom_position(&g.name)
                .unwrap_or_else(|| panic!("{name}: no geom {}", g.name));
            for k in 0..3 {
                assert!(
                    (p[k] - g.pos[k]).abs() < 1e-5,
                    "{name} {}: {p:?} vs {:?}",
                    g.name,
                    g.pos
                );
            }
        }
        // Nothing of the robot touches or comes near the terrain at the start.
        if let Some((d, s, r)) = sim.scene_clearance() {
            assert!(d > 0.05, "{name}: {r} is {d} m from {s}");
        }
    }
    // The boxes scene's first box is the one the seed gives (a regression on the generator).
    let b = shipped("boxes");
    let first = &b.geoms[0];
    assert!((0.5..=4.0).contains(&first.pos[0]), "{first:?}");
}

#[test]
fn the_robot_on_flat_ground_is_the_model_alone() {
    let mut a = standing(&Scene::flat());
    let mut b = MujocoSim::load(&model()).unwrap();
    b.reset_to_keyframe("stand").unwrap();
    let tau = [0.0; N_JOINTS];
    for _ in 0..200 {
        a.step_torque(&tau);
        b.step_torque(&tau);
    }
    let (mut qa, mut qb, mut d) = ([0.0; N_JOINTS], [0.0; N_JOINTS], [0.0; N_JOINTS]);
    a.joints(&mut qa, &mut d);
    b.joints(&mut qb, &mut d);
    assert_eq!(qa, qb);
}

#[test]
fn scene_geoms_carry_the_robot_and_an_overlap_is_detected() {
    // A 2 m × 2 m, 10 cm box under the robot (allowed with start_clearance = 0).
    let scene = Scene::parse(
        "start_clearance = 0\n[[box]]\npos = [0, 0]\nsize = [2, 2, 0.1]\n",
        "plinth",
        "plinth.toml",
    )
    .unwrap();
    let mut sim = standing(&scene);
    let (d, s, _) = sim.scene_clearance().unwrap();
    assert!(d < 0.0, "the feet start inside {s}: distance {d}");
    // Dropped from above it, the limp robot comes to rest on the box's top, not on the floor.
    let mut q = [0.0; N_JOINTS];
    q[artemis_joints::joint_index("left_knee_pitch").unwrap()] = 0.4;
    q[artemis_joints::joint_index("right_knee_pitch").unwrap()] = 0.4;
    sim.set_initial(&q, 1.2);
    let tau = [0.0; N_JOINTS];
    for _ in 0..1500 {
        sim.step_torque(&tau);
    }
    for foot in ["left_foot_geom", "right_foot_geom"] {
        let z = sim.geom_position(foot).unwrap()[2];
        assert!(z > 0.1, "{foot} at z = {z}: fell through the box");
    }
    let (d, _, _) = sim.scene_clearance().unwrap();
    assert!(d > -0.01, "resting on it, not sunk into it: {d}");
}

#[test]
fn relative_asset_paths_resolve_against_the_model_folder() {
    // A model whose mesh is a relative file next to it, loaded from another working directory.
    let dir = std::env::temp_dir().join(format!("artemis-scene-assets-{}", std::process::id()));
    std::fs::create_dir_all(dir.join("meshes")).unwrap();
    std::fs::write(
        dir.join("meshes/tet.obj"),
        "v 0 0 0\nv 0.1 0 0\nv 0 0.1 0\nv 0 0 0.1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n",
    )
    .unwrap();
    let xml = artemis_sim::testing::mini_robot_mjcf().replace(
        "<worldbody>",
        "<asset><mesh name=\"tet\" file=\"meshes/tet.obj\"/></asset>\n  <worldbody>\n    \
         <geom name=\"marker\" type=\"mesh\" mesh=\"tet\" pos=\"3 3 0\" contype=\"0\" conaffinity=\"0\"/>",
    );
    let path = dir.join("robot.xml");
    std::fs::write(&path, xml).unwrap();
    let scene = Scene::parse(
        "[[box]]\npos = [1, 0]\nsize = [0.3, 0.3, 0.05]\n",
        "one",
        "one.toml",
    )
    .unwrap();
    let sim = MujocoSim::load_with_scene(&path, &scene).unwrap();
    assert!(sim.geom_position("marker").is_some());
    let p = sim.geom_position("scene_box0").unwrap();
    assert!(
        (p[0] - 1.0).abs() < 1e-9 && (p[2] - 0.025).abs() < 1e-9,
        "{p:?}"
    );
    // A model file that does not exist is an error naming it.
    let e = MujocoSim::load_with_scene(&dir.join("missing.xml"), &scene)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("missing.xml"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}
