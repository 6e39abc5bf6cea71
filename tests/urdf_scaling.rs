//! URDF loading is linear in the links and joints: a chain of one revolute joint followed by
//! many fixed ones (a robot whose description splits one body into many links), read,
//! built into a system and evaluated. Before issue 27 the merging of fixed joints was cubic
//! in their number (here: 2000 links 2.0 s, 4000 links 14 s, 8000 links 139 s, 10 000
//! links 275 s, the building of the system growing as the cube), so the 20 000 links here
//! would have taken over half an hour; the test prints its times instead of asserting any.
//! A chain of 10 000 revolute joints is read and built too (iteration, not recursion, walks
//! every chain).
//!
//! `DMOC_URDF_CHAIN=2000,4000` runs other sizes (the times of the table).

use std::time::Instant;

use dmoc::mechanics::urdf::{UrdfOptions, UrdfSystem};
use dmoc::mechanics::LagrangianSystem;
use dmoc::urdf::Robot;

/// `links` links: `base`, then `l1` on a revolute joint, then `l2 … l{links-1}` each on a
/// fixed joint to the previous one (every one with mass, centre of mass and inertia).
fn chain(links: usize, movable_every: usize) -> String {
    let mut s = String::from("<robot name=\"chain\">\n<link name=\"base\"/>\n");
    for i in 1..links {
        s.push_str(&format!(
            "<link name=\"l{i}\"><inertial><origin xyz=\"0.001 0 0.0005\" rpy=\"0.1 0 0\"/><mass value=\"0.01\"/><inertia ixx=\"1e-6\" ixy=\"0\" ixz=\"0\" iyy=\"2e-6\" iyz=\"0\" izz=\"2e-6\"/></inertial></link>\n"
        ));
    }
    for i in 1..links {
        let kind = if i == 1 || (movable_every > 0 && i % movable_every == 0) {
            "revolute"
        } else {
            "fixed"
        };
        let parent = if i == 1 {
            "base".to_string()
        } else {
            format!("l{}", i - 1)
        };
        s.push_str(&format!(
            "<joint name=\"j{i}\" type=\"{kind}\"><parent link=\"{parent}\"/><child link=\"l{i}\"/><origin xyz=\"0.001 0 0\" rpy=\"0 0.001 0\"/><axis xyz=\"0 1 0\"/></joint>\n"
        ));
    }
    s.push_str("</robot>\n");
    s
}

/// Reads, builds and evaluates the chain; returns the seconds of (parse, system, evaluation).
fn load(links: usize) -> (f64, f64, f64) {
    let text = chain(links, 0);
    let t0 = Instant::now();
    let robot = Robot::parse(&text).unwrap();
    let t1 = Instant::now();
    assert_eq!(robot.links.len(), links);
    let sys = UrdfSystem::new(robot, &UrdfOptions::default()).unwrap();
    let t2 = Instant::now();
    assert_eq!(sys.dof(), 1);
    let p = sys.nominal_params().to_vec();
    let m = LagrangianSystem::<1>::mass_matrix(&sys, &[0.3], &p);
    let d = LagrangianSystem::<1>::lagrangian_derivatives(&sys, &[0.3], &[0.5], &p);
    let t3 = Instant::now();
    assert!(m[0][0] > 0.0 && (d.m[0][0] - m[0][0]).abs() <= 1e-12 * m[0][0]);
    (
        (t1 - t0).as_secs_f64(),
        (t2 - t1).as_secs_f64(),
        (t3 - t2).as_secs_f64(),
    )
}

#[test]
fn a_chain_of_twenty_thousand_fixed_joints_loads() {
    let sizes: Vec<usize> = match std::env::var("DMOC_URDF_CHAIN") {
        Ok(s) => s.split(',').map(|x| x.trim().parse().unwrap()).collect(),
        Err(_) => vec![20_000],
    };
    for links in sizes {
        let (parse, system, eval) = load(links);
        println!(
            "{links} links (1 revolute, {} fixed): parse {parse:.3} s, system {system:.3} s, M and one step's derivatives {eval:.4} s",
            links - 2
        );
    }
}

#[test]
fn a_chain_of_ten_thousand_revolute_joints_is_built_without_recursion() {
    let links = 10_001;
    let text = chain(links, 1);
    let t0 = Instant::now();
    let robot = Robot::parse(&text).unwrap();
    let sys = UrdfSystem::new(robot, &UrdfOptions::default()).unwrap();
    assert_eq!(sys.dof(), links - 1);
    println!(
        "{links} links, {} revolute joints: read and built in {:.3} s",
        links - 1,
        t0.elapsed().as_secs_f64()
    );
}
