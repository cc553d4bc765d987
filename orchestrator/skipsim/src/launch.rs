//! The launcher's throw: a rock set free above the water with a given velocity, attitude and
//! spin (the launcher system and its `[launch]` tables; the RK4 reference's start).

use cosim::ssp::Value;
use serde::Deserialize;

/// A launch as a person writes it (a `[launch]` table of a scenario or a sweep): speed (m/s),
/// `angle_deg` below the horizontal, `attack_deg` (the face pitched back, leading edge up),
/// `spin` about the face normal (rad/s), `tumble` (rad/s, the face pitching leading edge up
/// about the horizontal axis across the heading), `height` of the centre above the water (m)
/// and `heading_deg` from +x towards +y. Unset fields keep [`Launch::default`]'s.
#[derive(Debug, Clone, Copy, PartialEq, Default, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct LaunchSpec {
    pub speed: Option<f64>,
    pub angle_deg: Option<f64>,
    pub attack_deg: Option<f64>,
    pub spin: Option<f64>,
    pub tumble: Option<f64>,
    pub height: Option<f64>,
    pub heading_deg: Option<f64>,
}

impl LaunchSpec {
    /// `self` with `over`'s fields where it sets them.
    pub fn merged(&self, over: &LaunchSpec) -> LaunchSpec {
        LaunchSpec {
            speed: over.speed.or(self.speed),
            angle_deg: over.angle_deg.or(self.angle_deg),
            attack_deg: over.attack_deg.or(self.attack_deg),
            spin: over.spin.or(self.spin),
            tumble: over.tumble.or(self.tumble),
            height: over.height.or(self.height),
            heading_deg: over.heading_deg.or(self.heading_deg),
        }
    }

    /// The launch, in SI units.
    pub fn launch(&self) -> Launch {
        let d = Launch::default();
        Launch {
            speed: self.speed.unwrap_or(d.speed),
            angle: self.angle_deg.map_or(d.angle, f64::to_radians),
            attack: self.attack_deg.map_or(d.attack, f64::to_radians),
            spin: self.spin.unwrap_or(d.spin),
            tumble: self.tumble.unwrap_or(d.tumble),
            height: self.height.unwrap_or(d.height),
            heading: self.heading_deg.map_or(d.heading, f64::to_radians),
        }
    }
}

/// The launcher's factors, as sweep files name them (angles in degrees).
pub const LAUNCH_FACTORS: [&str; 7] = [
    "launch.speed",
    "launch.angle_deg",
    "launch.attack_deg",
    "launch.spin",
    "launch.tumble",
    "launch.height",
    "launch.heading_deg",
];

/// A launcher throw (the arm FMU's `rock_only` scene): the rock's centre at `height` above
/// the water, moving at `speed` along `heading` and `angle` below the horizontal, its face
/// pitched `attack` (leading edge up), spinning at `spin` about its axis and tumbling at
/// `tumble` (pitching leading edge up, about the horizontal axis across the heading). SI
/// units (m, m/s, rad, rad/s); files write it as a [`LaunchSpec`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Launch {
    pub speed: f64,
    pub angle: f64,
    pub attack: f64,
    pub spin: f64,
    pub tumble: f64,
    pub height: f64,
    pub heading: f64,
}

impl Default for Launch {
    fn default() -> Self {
        Launch {
            speed: 3.0,
            angle: 20f64.to_radians(),
            attack: 20f64.to_radians(),
            spin: 0.0,
            tumble: 0.0,
            height: 0.1,
            heading: 0.0,
        }
    }
}

impl Launch {
    /// Sets the field of a `launch.*` factor (angles in degrees, as the files write them).
    /// The value of the launcher factor `name` (`launch.speed`, ...), in the unit its name
    /// says: the inverse of [`Launch::set`].
    pub(crate) fn get(&self, name: &str) -> Option<f64> {
        Some(match name {
            "launch.speed" => self.speed,
            "launch.angle_deg" => self.angle.to_degrees(),
            "launch.attack_deg" => self.attack.to_degrees(),
            "launch.spin" => self.spin,
            "launch.tumble" => self.tumble,
            "launch.height" => self.height,
            "launch.heading_deg" => self.heading.to_degrees(),
            _ => return None,
        })
    }

    pub(crate) fn set(&mut self, name: &str, x: f64) -> Result<(), String> {
        match name {
            "launch.speed" => self.speed = x,
            "launch.angle_deg" => self.angle = x.to_radians(),
            "launch.attack_deg" => self.attack = x.to_radians(),
            "launch.spin" => self.spin = x,
            "launch.tumble" => self.tumble = x,
            "launch.height" => self.height = x,
            "launch.heading_deg" => self.heading = x.to_radians(),
            "launch.angle" | "launch.attack" | "launch.heading" => {
                return Err(format!(
                    "`{name}`: angles are written in degrees, as `{name}_deg`"
                ));
            }
            _ => {
                return Err(format!(
                    "`{name}`: the launcher's factors are {}",
                    LAUNCH_FACTORS.join(", ")
                ));
            }
        }
        Ok(())
    }

    /// Refuses a launch no stone can have, naming the field as files write it and what is
    /// accepted: speed in (0, 1000] m/s, angles below the horizontal and of attack in
    /// [-90, 90] deg, height of the centre in (0, 1000] m above the water, spin and tumble
    /// within +-10000 rad/s, a finite heading.
    pub fn check(&self) -> Result<(), String> {
        let deg = f64::to_degrees;
        let fields = [
            ("speed", self.speed, 0.0, false, 1000.0, "m/s"),
            ("angle_deg", deg(self.angle), -90.0, true, 90.0, "deg"),
            ("attack_deg", deg(self.attack), -90.0, true, 90.0, "deg"),
            ("height", self.height, 0.0, false, 1000.0, "m"),
            ("spin", self.spin, -1e4, true, 1e4, "rad/s"),
            ("tumble", self.tumble, -1e4, true, 1e4, "rad/s"),
            ("heading_deg", deg(self.heading), -1e6, true, 1e6, "deg"),
        ];
        for (name, x, lo, lo_in, hi, unit) in fields {
            let above = if lo_in { x >= lo } else { x > lo };
            if !(above && x <= hi) {
                let open = if lo_in { '[' } else { '(' };
                return Err(format!(
                    "{name} = {x:?} {unit}: expected {open}{lo:?}, {hi:?}] {unit}"
                ));
            }
        }
        Ok(())
    }

    /// The rock's initial state: position, quaternion (w, x, y, z), velocity, angular
    /// velocity.
    pub fn state(&self) -> ([f64; 3], [f64; 4], [f64; 3], [f64; 3]) {
        let (sh, ch) = self.heading.sin_cos();
        let (sa, ca) = self.angle.sin_cos();
        let v = [self.speed * ca * ch, self.speed * ca * sh, -self.speed * sa];
        // face normal pitched back by the attack angle (leading edge up): Rz(heading) Ry(-attack)
        let half_h = 0.5 * self.heading;
        let half_a = -0.5 * self.attack;
        let (qz, qy) = (
            [half_h.cos(), 0.0, 0.0, half_h.sin()],
            [half_a.cos(), 0.0, half_a.sin(), 0.0],
        );
        let q = quat_mul(qz, qy);
        let n = [
            -self.attack.sin() * ch,
            -self.attack.sin() * sh,
            self.attack.cos(),
        ];
        // leading edge up about the horizontal axis across the heading: -(-sin h, cos h, 0)
        let across = [sh, -ch, 0.0];
        let w = std::array::from_fn(|k| self.spin * n[k] + self.tumble * across[k]);
        ([0.0, 0.0, self.height], q, v, w)
    }

    /// The arm FMU's parameter values of this throw.
    pub fn parameters(&self) -> Vec<(String, Value)> {
        let (p, q, v, w) = self.state();
        let mut out = Vec::new();
        for (name, vals) in [
            ("arm.rock.p0", &p[..]),
            ("arm.rock.quat0", &q[..]),
            ("arm.rock.v0", &v[..]),
            ("arm.rock.w0", &w[..]),
        ] {
            for (i, x) in vals.iter().enumerate() {
                out.push((format!("{name}[{}]", i + 1), Value::Real(*x)));
            }
        }
        out
    }
}

fn quat_mul(a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
    [
        a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
        a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
        a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
        a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A launch no stone can have is refused naming the field; the default is accepted.
    #[test]
    fn impossible_launches_are_refused_by_field() {
        assert!(Launch::default().check().is_ok());
        for (l, field) in [
            (
                Launch {
                    speed: -4.0,
                    ..Launch::default()
                },
                "speed = -4.0",
            ),
            (
                Launch {
                    speed: 1e308,
                    ..Launch::default()
                },
                "speed = 1e308",
            ),
            (
                Launch {
                    speed: f64::NAN,
                    ..Launch::default()
                },
                "speed = NaN",
            ),
            (
                Launch {
                    height: -1.0,
                    ..Launch::default()
                },
                "height = -1.0",
            ),
            (
                Launch {
                    attack: 2.0,
                    ..Launch::default()
                },
                "attack_deg",
            ),
            (
                Launch {
                    spin: f64::INFINITY,
                    ..Launch::default()
                },
                "spin = inf",
            ),
        ] {
            let e = l.check().unwrap_err();
            assert!(e.contains(field), "{e}");
        }
    }

    /// The launch state: speed and angle below the horizontal, the face normal pitched back
    /// by the attack angle (its leading edge up), the spin about the normal.
    #[test]
    fn a_launch_points_where_it_says() {
        let l = Launch {
            speed: 5.0,
            angle: 0.2,
            attack: 0.3,
            spin: 10.0,
            tumble: 0.0,
            height: 0.5,
            heading: 0.4,
        };
        let (p, q, v, w) = l.state();
        assert_eq!(p, [0.0, 0.0, 0.5]);
        let vn = nalgebra::Vector3::from(v);
        assert!((vn.norm() - 5.0).abs() < 1e-12);
        assert!((v[2] / 5.0 + 0.2f64.sin()).abs() < 1e-12);
        assert!((v[1].atan2(v[0]) - 0.4).abs() < 1e-12);
        let rot = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            q[0], q[1], q[2], q[3],
        ));
        let n = rot * nalgebra::Vector3::z();
        // tilted back against the heading by the attack angle
        let heading = nalgebra::Vector3::new(0.4f64.cos(), 0.4f64.sin(), 0.0);
        assert!((n.dot(&heading) + 0.3f64.sin()).abs() < 1e-12);
        assert!((n.z - 0.3f64.cos()).abs() < 1e-12);
        assert!((nalgebra::Vector3::from(w) - 10.0 * n).norm() < 1e-12);
        // a tumble pitches the leading edge up: the attack angle grows at the tumble rate
        let tumbling = Launch {
            spin: 0.0,
            tumble: 2.0,
            ..l
        };
        let (_, _, _, w) = tumbling.state();
        let w = nalgebra::Vector3::from(w);
        assert!(w.dot(&n).abs() < 1e-12 && w.z.abs() < 1e-12);
        let dt = 1e-7;
        let later = nalgebra::UnitQuaternion::from_scaled_axis(w * dt) * n;
        let attack = |n: &nalgebra::Vector3<f64>| (-n.dot(&heading)).atan2(n.z);
        let rate = (attack(&later) - attack(&n)) / dt;
        assert!((rate - 2.0).abs() < 1e-6, "{rate}");
    }
}
