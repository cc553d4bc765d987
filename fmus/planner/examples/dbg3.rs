use models::{Arm, Scene, data_dir};
use planner::kinematics::Kinematics;
use nalgebra::Matrix6x1;
fn main() {
    let scene = Scene::load(data_dir()).unwrap();
    let kin = Kinematics::new(Arm::load(&scene, None).unwrap());
    let limits = kin.arm.arm_limits();
    let q = scene.robot.q0;
    let (_, j) = kin.jacobian(&q);
    let v = Matrix6x1::new(0.0, 0.0, 0.1, 0.05, 0.0, -0.02);
    let params = planner::diffik::Params { dt: 1e-3, acceleration_scale: 0.5, ..Default::default() };
    let t = std::time::Instant::now();
    let n = 2000;
    let mut s = None;
    for _ in 0..n { s = Some(planner::diffik::solve(&params, &limits, &q, &[0.0;7], &q, &j, &v).unwrap()); }
    println!("{:.1} us per solve {:?}", t.elapsed().as_secs_f64()*1e6/n as f64, s.unwrap());
}
