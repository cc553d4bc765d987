use models::{Arm, Scene, data_dir};
use planner::kinematics::Kinematics;
use planner::throw::*;
fn main() {
    let scene = Scene::load(data_dir()).unwrap();
    let kin = Kinematics::new(Arm::load(&scene, None).unwrap());
    let free = Request::new(0.3, 3.0, 20f64.to_radians());
    let limited = Request { max_tumble: Some(0.3), ..free.clone() };
    let f = plan(&kin, &free).unwrap();
    let t = std::time::Instant::now();
    let w = plan_from(&kin, &limited, Some(&f));
    println!("warm from free: ok {} {:.1} ms", w.is_ok(), t.elapsed().as_secs_f64()*1e3);
    let failed = plan(&kin, &limited).unwrap_err();
    let t = std::time::Instant::now();
    let (v, m) = max_feasible_from(&kin, &limited, LONGEST_THROW, 3.0, Some(&failed));
    println!("max from failed: {v:.3} {:?} {:.1} ms", m.as_ref().map(|m| m.iterations), t.elapsed().as_secs_f64()*1e3);
    if let Some(m) = m { let w = plan_from(&kin, &limited, Some(&m)); println!("plan from max: {}", w.is_ok()); }
    for r in [&free, &limited] {
        let t = std::time::Instant::now();
        let s = plan(&kin, r);
        let ok = s.is_ok();
        let s = match s { Ok(s) => s, Err(s) => s };
        println!("ok {ok} it {} T {:.3} v {:?} p {:?} {:.1} ms", s.iterations, s.duration, s.release_v, s.release_p, t.elapsed().as_secs_f64()*1e3);
    }
}
#[allow(dead_code)]
fn unused() {}
