//! MJCF writer: the same tree as the URDF, as nested MuJoCo bodies.

use std::fmt::Write as _;

use artemis_model::spatial::Se3;
use artemis_model::{Data, Model, frames_forward_kinematics};

use crate::{Description, GenError, Shape, clean, clean3, f, v3};

/// MuJoCo timestep [s]: the 1 kHz hardware loop.
pub const TIMESTEP: f64 = 0.001;
/// Radius of the toe and heel sensor sites [m]: the touch sensors count contacts inside them.
pub const CONTACT_SITE_RADIUS: f64 = 0.025;

fn quat_wxyz(m: &Se3) -> String {
    let q = m.quaternion_xyzw();
    let s = if q[3] < 0.0 { -1.0 } else { 1.0 };
    format!(
        "{} {} {} {}",
        f(clean(s * q[3])),
        f(clean(s * q[0])),
        f(clean(s * q[1])),
        f(clean(s * q[2]))
    )
}

fn write_geoms(out: &mut String, desc: &Description, link: &str, indent: &str) {
    for (l, shape, foot) in &desc.shapes {
        if l != link {
            continue;
        }
        let class = if *foot { "foot" } else { "collision" };
        match shape {
            Shape::Capsule { a, b, radius } => {
                let (a, b) = (clean3(a), clean3(b));
                if (b - a).norm() < 1e-9 {
                    let _ = writeln!(
                        out,
                        "{indent}<geom class=\"{class}\" type=\"sphere\" pos=\"{}\" size=\"{}\"/>",
                        v3(&a),
                        f(*radius)
                    );
                } else {
                    let _ = writeln!(
                        out,
                        "{indent}<geom class=\"{class}\" name=\"{link}_geom\" type=\"capsule\" fromto=\"{} {}\" size=\"{}\"/>",
                        v3(&a),
                        v3(&b),
                        f(*radius)
                    );
                }
            }
            Shape::Box { center, half } => {
                let _ = writeln!(
                    out,
                    "{indent}<geom class=\"{class}\" type=\"box\" pos=\"{}\" size=\"{}\"/>",
                    v3(center),
                    v3(half)
                );
            }
            Shape::Sphere { center, radius } => {
                let _ = writeln!(
                    out,
                    "{indent}<geom class=\"{class}\" type=\"sphere\" pos=\"{}\" size=\"{}\"/>",
                    v3(&clean3(center)),
                    f(*radius)
                );
            }
        }
    }
}

fn write_body(
    out: &mut String,
    desc: &Description,
    name: &str,
    depth: usize,
) -> Result<(), GenError> {
    let indent = "  ".repeat(depth + 1);
    if let Some(ine) = desc.inertials.get(name) {
        let i = &ine.inertia;
        let _ = writeln!(
            out,
            "{indent}<inertial pos=\"{}\" mass=\"{}\" fullinertia=\"{} {} {} {} {} {}\"/>",
            v3(&clean3(&ine.com)),
            f(ine.mass),
            f(clean(i[(0, 0)])),
            f(clean(i[(1, 1)])),
            f(clean(i[(2, 2)])),
            f(clean(i[(0, 1)])),
            f(clean(i[(0, 2)])),
            f(clean(i[(1, 2)]))
        );
    }
    write_geoms(out, desc, name, &indent);
    // Fixed frames riding on this body become sites.
    for fr in &desc.frames {
        if fr.joint.is_some() || fr.parent.is_none() || fr.name == name {
            continue;
        }
        if desc.moving_parent(&fr.name) != name {
            continue;
        }
        let rel = desc.relative_pose(name, &fr.name)?;
        let size = if fr.name.ends_with("_toe") || fr.name.ends_with("_heel") {
            CONTACT_SITE_RADIUS
        } else {
            0.01
        };
        let _ = writeln!(
            out,
            "{indent}<site name=\"{}\" pos=\"{}\" quat=\"{}\" size=\"{}\"/>",
            fr.name,
            v3(&clean3(&rel.t)),
            quat_wxyz(&rel),
            f(size)
        );
    }
    // Moving children.
    for child in desc.frames.iter().filter(|c| c.joint.is_some()) {
        let parent_moving = desc.moving_parent(child.parent.as_deref().unwrap_or("body"));
        if parent_moving != name {
            continue;
        }
        let rel = desc.relative_pose(name, &child.name)?;
        let joint = child.joint.as_deref().unwrap_or_default();
        let jd = desc
            .joints
            .iter()
            .find(|j| j.name == joint)
            .ok_or_else(|| GenError::Inconsistent(format!("joint `{joint}` unresolved")))?;
        let range = jd.hard.unwrap_or(jd.soft);
        let _ = writeln!(
            out,
            "{indent}<body name=\"{}\" pos=\"{}\" quat=\"{}\">",
            child.name,
            v3(&clean3(&rel.t)),
            quat_wxyz(&rel)
        );
        let _ = writeln!(
            out,
            "{indent}  <joint name=\"{joint}\" axis=\"0 0 1\" range=\"{} {}\" armature=\"{}\"/>",
            f(range[0]),
            f(range[1]),
            f(jd.reflected_inertia)
        );
        write_body(out, desc, &child.name, depth + 1)?;
        let _ = writeln!(out, "{indent}</body>");
    }
    Ok(())
}

/// `<contact><exclude>` for the ignored link pairs, by the bodies that carry their shapes. Pairs on
/// one body never collide and parent-child bodies are filtered by MuJoCo itself.
fn write_excludes(out: &mut String, desc: &Description) {
    let mut seen: Vec<(String, String)> = Vec::new();
    for (a, b) in &desc.ignore {
        let (ba, bb) = (desc.moving_parent(a), desc.moving_parent(b));
        if ba == bb
            || seen
                .iter()
                .any(|(x, y)| (x == ba && y == bb) || (x == bb && y == ba))
        {
            continue;
        }
        seen.push((ba.to_string(), bb.to_string()));
    }
    if seen.is_empty() {
        return;
    }
    out.push_str("  <contact>\n");
    for (a, b) in &seen {
        let _ = writeln!(out, "    <exclude body1=\"{a}\" body2=\"{b}\"/>");
    }
    out.push_str("  </contact>\n");
}

/// Base height that puts the lowest toe or heel on the floor for joint values `joints`.
fn standing_height(model: &Model, joints: &[f64; 20]) -> Result<f64, GenError> {
    let mut data = Data::new(model);
    let mut q = model.neutral();
    q[7..].copy_from_slice(joints);
    frames_forward_kinematics(model, &mut data, &q);
    let mut lowest = f64::INFINITY;
    for name in ["left_toe", "left_heel", "right_toe", "right_heel"] {
        let i = model
            .frame_index(name)
            .ok_or_else(|| GenError::Inconsistent(format!("no frame {name}")))?;
        lowest = lowest.min(data.o_mf[i].t.z);
    }
    Ok(-lowest)
}

/// Writes the MJCF.
pub fn write(desc: &Description, model: &Model) -> Result<String, GenError> {
    let mut s = String::new();
    s.push_str(
        "<!-- Generated by tools/modelgen from models/source/artemis-tables.toml. Do not edit.\n",
    );
    s.push_str("     Same kinematics and inertia as artemis.urdf. Joint armature = reflected inertia (Table 4.5),\n");
    s.push_str("     joint range = hard limits where Appendix C gives them, motors clamp at the soft torque limits.\n");
    s.push_str("     Robot geoms collide with the floor (bit 1) and with each other (bit 2: contype 3, conaffinity 2)\n");
    s.push_str("     except adjacent links (MuJoCo's parent filter) and the Appendix A pairs in <contact>, the list\n");
    s.push_str(
        "     the safety process's self-collision check reads from artemis-collision.toml. -->\n",
    );
    s.push_str("<mujoco model=\"artemis\">\n");
    s.push_str("  <compiler angle=\"radian\" autolimits=\"true\"/>\n");
    let _ = writeln!(
        s,
        "  <option timestep=\"{}\" integrator=\"implicitfast\"/>",
        f(TIMESTEP)
    );
    s.push_str("  <statistic center=\"0 0 0.7\" extent=\"1.5\"/>\n");
    s.push_str("  <default>\n");
    s.push_str("    <geom contype=\"3\" conaffinity=\"2\" condim=\"3\" friction=\"1 0.005 0.0001\" rgba=\"0.75 0.75 0.78 1\"/>\n");
    s.push_str("    <default class=\"collision\"/>\n");
    s.push_str("    <default class=\"foot\">\n      <geom rgba=\"0.15 0.15 0.15 1\" priority=\"1\" solref=\"0.005 1\"/>\n    </default>\n");
    s.push_str("  </default>\n");
    s.push_str("  <asset>\n");
    s.push_str("    <texture name=\"grid\" type=\"2d\" builtin=\"checker\" rgb1=\"0.2 0.3 0.4\" rgb2=\"0.3 0.4 0.5\" width=\"512\" height=\"512\"/>\n");
    s.push_str(
        "    <material name=\"grid\" texture=\"grid\" texrepeat=\"8 8\" reflectance=\"0.1\"/>\n",
    );
    s.push_str("  </asset>\n");
    s.push_str("  <worldbody>\n");
    s.push_str("    <light pos=\"0 0 4\" dir=\"0 0 -1\" directional=\"true\"/>\n");
    s.push_str("    <geom name=\"floor\" type=\"plane\" size=\"0 0 0.05\" material=\"grid\" contype=\"1\" conaffinity=\"1\"/>\n");
    // qpos0 (all joints zero, legs straight) stands on the floor too; keyframes set their own height.
    let h = standing_height(model, &[0.0; 20])?;
    let _ = writeln!(s, "    <body name=\"body\" pos=\"0 0 {}\">", f(clean(h)));
    s.push_str("      <freejoint name=\"base\"/>\n");
    s.push_str("      <site name=\"imu\" pos=\"0 0 0\" size=\"0.01\"/>\n");
    write_body(&mut s, desc, "body", 2)?;
    s.push_str("    </body>\n");
    s.push_str("  </worldbody>\n");
    write_excludes(&mut s, desc);
    s.push_str("  <actuator>\n");
    for j in &desc.joints {
        let _ = writeln!(
            s,
            "    <motor name=\"{0}\" joint=\"{0}\" ctrlrange=\"{1} {2}\"/>",
            j.name,
            f(-j.soft_torque),
            f(j.soft_torque)
        );
    }
    s.push_str("  </actuator>\n");
    s.push_str("  <sensor>\n");
    s.push_str("    <accelerometer name=\"imu_accel\" site=\"imu\"/>\n");
    s.push_str("    <gyro name=\"imu_gyro\" site=\"imu\"/>\n");
    s.push_str("    <framequat name=\"imu_quat\" objtype=\"site\" objname=\"imu\"/>\n");
    for side in ["left", "right"] {
        for end in ["toe", "heel"] {
            let _ = writeln!(
                s,
                "    <touch name=\"{side}_{end}_force\" site=\"{side}_{end}\"/>"
            );
        }
    }
    s.push_str("  </sensor>\n");
    s.push_str("  <keyframe>\n");
    for (name, joints) in &desc.keyframes {
        let hk = standing_height(model, joints)?;
        let js: Vec<String> = joints.iter().map(|x| f(*x)).collect();
        let _ = writeln!(
            s,
            "    <key name=\"{name}\" qpos=\"0 0 {} 1 0 0 0 {}\"/>",
            f(clean(hk)),
            js.join(" ")
        );
    }
    s.push_str("  </keyframe>\n");
    s.push_str("</mujoco>\n");
    Ok(s)
}
