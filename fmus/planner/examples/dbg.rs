use models::{Arm, ArmModel, Scene, data_dir};
use planner::kinematics::Kinematics;
use planner::throw::*;
fn main() {
    let args: Vec<f64> = std::env::args().skip(1).map(|a| a.parse().unwrap()).collect();
    let scene = Scene::load(data_dir()).unwrap();
    let model = if args[0] == 14.0 { ArmModel::Iiwa14 } else { ArmModel::Iiwa7 };
    let kin = Kinematics::new(Arm::load(&scene, Some(model)).unwrap());
    let keep_out = planner::task::Geometry::new(&scene).keep_out(&scene);
    let req = Request { keep_out: Some(keep_out), ..Request::new(args[1], args[2], 20f64.to_radians()) };
    let t = std::time::Instant::now();
    let s = plan(&kin, &req);
    let ok = s.is_ok();
    let s = match s { Ok(s) => s, Err(s) => s };
    println!("plan: ok {ok} it {} T {:.3} v {:.3} {:.1} ms", s.iterations, s.duration, s.release_v.norm(), t.elapsed().as_secs_f64()*1e3);
    if !ok {
        let t = std::time::Instant::now();
        let (v, m) = max_feasible_from(&kin, &req, LONGEST_THROW, req.speed, Some(&s));
        println!("max: {v:.3} it {:?} {:.1} ms", m.map(|m| m.iterations), t.elapsed().as_secs_f64()*1e3);
    }
}
