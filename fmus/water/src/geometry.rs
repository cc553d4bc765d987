//! Exact wetted area of a thin disc (the rock) crossing a horizontal water plane.
//!
//! The rock is a cylinder of radius `R` and thickness `th`. Of its two flat faces, the one in
//! the water is the lower one; `n` is the face normal that points out of the water (the rock's
//! symmetry axis, signed so that `n.z >= 0`). The plane of that face cuts the water plane in a
//! straight line, so the immersed part of the face is a circular segment. Its sagitta, measured
//! in the face plane from the lowest rim point, is `s = h / sin(tilt)`, where `h` is the
//! immersion depth of the lowest point and `tilt` the angle between `n` and the vertical.
//! This holds for any heading and bank: the direction of steepest descent in the face plane is
//! computed from the full orientation, not assumed to be along +x.

use nalgebra::{UnitQuaternion, Vector3};

/// The rock's shape.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Disk {
    pub radius: f64,
    pub thickness: f64,
}

/// The immersed part of the rock's lower face.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Wetted {
    /// Area of the immersed circular segment (m^2), 0 out of the water, pi R^2 when the whole
    /// face is under.
    pub area: f64,
    /// Centroid of the immersed segment, world frame (m). The face centre when fully immersed;
    /// the lowest rim point when not touching.
    pub centroid: Vector3<f64>,
    /// Unit normal of the wetted face pointing out of the water (`n.z >= 0`).
    pub normal: Vector3<f64>,
    /// Immersion depth of the lowest point below the surface (m); negative when airborne (then
    /// it is minus the clearance).
    pub depth: f64,
    /// Height of the rock's highest point above the surface (m); negative when fully submerged.
    pub top_clearance: f64,
    /// Angle between the face normal and the vertical (rad), in [0, pi/2].
    pub tilt: f64,
    /// The segment's sagitta in the face plane, from the lowest rim point up the face (m;
    /// 0 when dry, `2 R` when the face is all under; a flat face is all or nothing).
    pub sagitta: f64,
    /// The disc's radius `R` (m).
    pub radius: f64,
    /// The centre of the lower face (m) and the steepest-ascent unit direction in its plane
    /// (zero for a flat face).
    pub face: Vector3<f64>,
    pub up: Vector3<f64>,
}

impl Wetted {
    /// The area and centroid of the segment that reaches `k` times as far up the face as the
    /// water's undisturbed surface does (capped at the whole face): the wetted part when the
    /// water rises ahead of the face (Wagner's water-entry theory: k = 4/pi in 3-D, pi/2 in 2-D). `k = 1` gives
    /// `area` and `centroid`.
    pub fn grown(&self, k: f64) -> (f64, Vector3<f64>) {
        if self.area <= 0.0 || self.up == Vector3::zeros() {
            return (self.area, self.centroid);
        }
        let r = self.radius;
        let s = (k * self.sagitta).min(2.0 * r);
        (
            segment_area(r, s),
            self.face - segment_centroid_offset(r, s) * self.up,
        )
    }
}

/// Area of a circular segment of a circle of radius `r` with sagitta `s` in [0, 2r].
pub fn segment_area(r: f64, s: f64) -> f64 {
    let s = s.clamp(0.0, 2.0 * r);
    let d = r - s; // signed distance from the centre to the chord
    r * r * (d / r).clamp(-1.0, 1.0).acos() - d * (r * r - d * d).max(0.0).sqrt()
}

/// Distance from the circle centre to the centroid of the segment (towards the segment).
pub fn segment_centroid_offset(r: f64, s: f64) -> f64 {
    let a = segment_area(r, s);
    if a <= 0.0 {
        return r;
    }
    let d = r - s.clamp(0.0, 2.0 * r);
    let half_chord = (r * r - d * d).max(0.0).sqrt();
    2.0 * half_chord.powi(3) / (3.0 * a)
}

/// The wetted part of the lower face for the rock's centre `p` and orientation `q` (the body
/// z axis is the disc axis), water surface at `surface_z`.
pub fn wetted(disk: &Disk, p: &Vector3<f64>, q: &UnitQuaternion<f64>, surface_z: f64) -> Wetted {
    let r = disk.radius;
    let axis = q * Vector3::z();
    let n = if axis.z >= 0.0 { axis } else { -axis };
    let face = p - 0.5 * disk.thickness * n;
    let top = p + 0.5 * disk.thickness * n;
    // Steepest-ascent direction within the face plane; |g| = sin(tilt).
    let g = Vector3::z() - n.z * n;
    let sin_tilt = g.norm();
    let tilt = sin_tilt.atan2(n.z);
    if sin_tilt < 1e-12 {
        let depth = surface_z - face.z;
        let full = std::f64::consts::PI * r * r;
        return Wetted {
            area: if depth > 0.0 { full } else { 0.0 },
            centroid: face,
            normal: n,
            depth,
            top_clearance: top.z - surface_z,
            tilt,
            sagitta: if depth > 0.0 { 2.0 * r } else { 0.0 },
            radius: r,
            face,
            up: Vector3::zeros(),
        };
    }
    let up = g / sin_tilt;
    let lowest = face - r * up;
    let highest = top + r * up;
    let depth = surface_z - lowest.z;
    let sagitta = depth / sin_tilt;
    let (area, centroid) = if sagitta <= 0.0 {
        (0.0, lowest)
    } else if sagitta >= 2.0 * r {
        (std::f64::consts::PI * r * r, face)
    } else {
        let a = segment_area(r, sagitta);
        (a, face - segment_centroid_offset(r, sagitta) * up)
    };
    Wetted {
        area,
        centroid,
        normal: n,
        depth,
        top_clearance: highest.z - surface_z,
        tilt,
        sagitta: sagitta.clamp(0.0, 2.0 * r),
        radius: r,
        face,
        up,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    const DISK: Disk = Disk {
        radius: 0.05,
        thickness: 0.01,
    };

    fn pitched(angle: f64) -> UnitQuaternion<f64> {
        UnitQuaternion::from_axis_angle(&Vector3::y_axis(), angle)
    }

    #[test]
    fn segment_area_closed_forms() {
        let r = 0.3;
        assert_eq!(segment_area(r, 0.0), 0.0);
        assert!((segment_area(r, r) - PI * r * r / 2.0).abs() < 1e-15);
        assert!((segment_area(r, 2.0 * r) - PI * r * r).abs() < 1e-15);
        // quarter-chord: sagitta r/2 -> half-angle 60 deg: r^2 (pi/3 - sqrt(3)/4)
        let expect = r * r * (PI / 3.0 - 3f64.sqrt() / 4.0);
        assert!((segment_area(r, r / 2.0) - expect).abs() < 1e-15);
        // centroid of a half disc: 4r / (3 pi)
        assert!((segment_centroid_offset(r, r) - 4.0 * r / (3.0 * PI)).abs() < 1e-15);
    }

    #[test]
    fn flat_disc_is_all_or_nothing() {
        let q = UnitQuaternion::identity();
        let above = wetted(&DISK, &Vector3::new(0.0, 0.0, 0.0051), &q, 0.0);
        assert_eq!(above.area, 0.0);
        assert!((above.depth + 0.0001).abs() < 1e-15);
        let below = wetted(&DISK, &Vector3::new(0.0, 0.0, 0.004), &q, 0.0);
        assert!((below.area - PI * 0.05f64.powi(2)).abs() < 1e-15);
        assert_eq!(below.normal, Vector3::z());
        assert!((below.depth - 0.001).abs() < 1e-15);
    }

    #[test]
    fn tilted_disc_zero_partial_full() {
        let a: f64 = 20f64.to_radians();
        let q = pitched(a);
        let r = DISK.radius;
        // place the lowest point exactly at depth h
        for (h, expect_sagitta) in [
            (-0.001, 0.0),
            (0.0, 0.0),
            (0.25 * r * a.sin(), 0.25 * r),
            (r * a.sin(), r),
            (1.5 * r * a.sin(), 1.5 * r),
            (3.0 * r * a.sin(), 2.0 * r),
        ] {
            // lowest point of lower face: centre - th/2 n - r up, z = cz - th/2 cos a - r sin a
            let cz = -h + 0.5 * DISK.thickness * a.cos() + r * a.sin();
            let w = wetted(&DISK, &Vector3::new(0.3, -0.2, cz), &q, 0.0);
            assert!((w.depth - h).abs() < 1e-14, "depth {} vs {h}", w.depth);
            assert!((w.tilt - a).abs() < 1e-14);
            let expect = segment_area(r, expect_sagitta);
            assert!(
                (w.area - expect).abs() < 1e-14,
                "h {h}: {} vs {expect}",
                w.area
            );
        }
    }

    #[test]
    fn half_immersed_centroid_on_the_low_side() {
        // pitch the nose up (rotation about +y by -a raises the +x edge); the low side is -x
        let a: f64 = 30f64.to_radians();
        let q = pitched(-a);
        let r = DISK.radius;
        let p = Vector3::new(0.0, 0.0, 0.5 * DISK.thickness * a.cos());
        let w = wetted(&DISK, &p, &q, 0.0);
        assert!((w.area - PI * r * r / 2.0).abs() < 1e-14);
        let off = 4.0 * r / (3.0 * PI);
        // face centre is at z=0, the low side is -x rotated into the face plane
        let expect = Vector3::new(-off * a.cos(), 0.0, -off * a.sin())
            + Vector3::new(0.5 * DISK.thickness * a.sin(), 0.0, 0.0);
        assert!((w.centroid - expect).norm() < 1e-14, "{:?}", w.centroid);
        assert!(
            w.normal.x < 0.0,
            "normal tilts backwards for a nose-up disc"
        );
    }

    #[test]
    fn upside_down_rock_uses_the_other_face() {
        let q = pitched(PI);
        let w = wetted(&DISK, &Vector3::new(0.0, 0.0, 0.004), &q, 0.0);
        assert!((w.normal - Vector3::z()).norm() < 1e-15);
        assert!((w.area - PI * DISK.radius.powi(2)).abs() < 1e-15);
    }

    #[test]
    fn any_heading_and_bank_give_the_same_area() {
        // The same tilt about a horizontal axis of any direction and the same immersion give
        // the same area; a yaw about the vertical changes nothing.
        let r = DISK.radius;
        let tilt: f64 = 25f64.to_radians();
        let h = 0.6 * r * tilt.sin();
        let reference = segment_area(r, 0.6 * r);
        for k in 0..12 {
            let heading = k as f64 * PI / 6.0;
            let axis =
                nalgebra::Unit::new_normalize(Vector3::new(heading.cos(), heading.sin(), 0.0));
            let yaw = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.7 * k as f64);
            let q = UnitQuaternion::from_axis_angle(&axis, tilt) * yaw;
            let cz = -h + 0.5 * DISK.thickness * tilt.cos() + r * tilt.sin();
            let w = wetted(&DISK, &Vector3::new(1.0, 2.0, cz), &q, 0.0);
            assert!((w.area - reference).abs() < 1e-14, "heading {heading}");
            assert!((w.tilt - tilt).abs() < 1e-13);
        }
    }

    #[test]
    fn surface_height_is_a_shift() {
        let q = pitched(0.3);
        let p = Vector3::new(0.0, 0.0, 0.001);
        let a = wetted(&DISK, &p, &q, 0.0);
        let b = wetted(&DISK, &(p + Vector3::new(0.0, 0.0, 2.5)), &q, 2.5);
        assert!((a.area - b.area).abs() < 1e-13);
        assert!((a.depth - b.depth).abs() < 1e-13);
    }
}
