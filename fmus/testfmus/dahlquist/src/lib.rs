//! Test FMU: the Dahlquist equation with an input, `x' = -k x + u`, stepped exactly for an
//! input held over each step: `x(t + h) = x e^(-k h) + u (1 - e^(-k h)) / k`. With `u = 0` the
//! result is the closed form `x0 e^(-k t)` to rounding, for any step: a reference against which
//! importers and master algorithms are checked. `fail_at` makes it return fmi2Error from a
//! given time on, to test how a master reports an FMU that fails mid-run. Exported through the same glue as the product
//! FMUs; it keeps no global state (tests run several instances in one process).

use fmi2::model::{Causality::*, ModelInfo};
use fmi2::{Context, EventLog, Model, ModelError, Values};
use serde::{Deserialize, Serialize};

pub const VR_X: u32 = 0;
pub const VR_U: u32 = 1;
pub const VR_K: u32 = 2;
pub const VR_X0: u32 = 3;
pub const VR_STEPS: u32 = 4;
pub const VR_FAIL_AT: u32 = 5;
pub const VR_FAILURE: u32 = 6;
pub const VR_DXDT: u32 = 7;
/// With `failure = 5`: the longest step fmi2DoStep takes from `fail_at` on (longer ones are
/// discarded), for testing a master's rollback.
pub const DISCARD_ABOVE: f64 = 0.01;

fmi2::export_fmu!(crate::Dahlquist);
fmi2::export_fmu3!(crate::Dahlquist);

#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct Dahlquist {
    x: f64,
    steps: i32,
}

/// One exact step of `x' = -k x + u` with `u` held.
pub fn exact_step(x: f64, u: f64, k: f64, h: f64) -> f64 {
    let decay = (-k * h).exp();
    // (1 - e^(-kh)) / k, continuous at k = 0 (limit h)
    let gain = if (k * h).abs() < 1e-8 {
        h * (1.0 - 0.5 * k * h)
    } else {
        -(-k * h).exp_m1() / k
    };
    x * decay + u * gain
}

impl Model for Dahlquist {
    fn info() -> ModelInfo {
        let mut m = ModelInfo::new("dahlquist", "Test FMU: x' = -k x + u, stepped exactly");
        m.default_stop = 10.0;
        m.default_step = 0.1;
        m.real(VR_X, "x", Output, "1")
            .doc("State x")
            .depends_on(&[]);
        m.real(VR_U, "u", Input, "1/s")
            .start(0.0)
            .doc("Input u (held over each step)");
        m.real(VR_K, "k", Parameter, "1/s")
            .start(1.0)
            .range(-100.0, 1e6)
            .doc("Decay rate k");
        m.real(VR_X0, "x0", Parameter, "1")
            .start(1.0)
            .range(-1e12, 1e12)
            .doc("Initial state");
        m.real(VR_FAIL_AT, "fail_at", Parameter, "s")
            .start(-1.0)
            .range(-1.0, 1e12)
            .doc("For testing masters: from this time on fmi2DoStep misbehaves as `failure` says (negative: never)");
        m.integer(VR_FAILURE, "failure", Parameter)
            .start(1)
            .int_range(1, 5)
            .doc("How fmi2DoStep misbehaves from fail_at on: 1 returns fmi2Error, 2 never returns (a hang), 3 panics (fmi2Fatal), 4 makes x NaN, 5 discards (fmi2Discard) every step longer than DISCARD_ABOVE = 10 ms");
        m.real(VR_DXDT, "dxdt", Output, "1/s")
            .doc("The rate -k x + u (connectable to another Dahlquist FMU's input)");
        m.integer(VR_STEPS, "steps", Output)
            .doc("Number of steps taken")
            .depends_on(&[]);
        m.finish()
    }

    fn instantiate(_ctx: &Context) -> Result<Self, String> {
        Ok(Self::default())
    }

    fn exit_initialization(
        &mut self,
        v: &Values,
        _t: f64,
        _log: &mut dyn EventLog,
    ) -> Result<(), String> {
        self.x = v.real(VR_X0);
        self.steps = 0;
        Ok(())
    }

    fn update_outputs(&self, v: &mut Values, _t: f64) -> Result<(), String> {
        v.set_real(VR_X, self.x);
        v.set_real(VR_DXDT, -v.real(VR_K) * self.x + v.real(VR_U));
        v.set_integer(VR_STEPS, self.steps);
        Ok(())
    }

    fn do_step(
        &mut self,
        v: &mut Values,
        t: f64,
        h: f64,
        _log: &mut dyn EventLog,
    ) -> Result<(), ModelError> {
        let fail_at = v.real(VR_FAIL_AT);
        if fail_at >= 0.0 && t >= fail_at {
            match v.integer(VR_FAILURE) {
                2 => loop {
                    // a hang, as asked: a master must give up on it (skipsim run --step-timeout)
                    std::thread::sleep(std::time::Duration::from_millis(20));
                },
                3 => panic!("panicking at t = {t} s as asked (failure = 3)"),
                4 => {
                    self.x = f64::NAN;
                    self.steps += 1;
                    return Ok(());
                }
                5 if h > DISCARD_ABOVE => {
                    return Err(ModelError::Discard(format!(
                        "a step of {h} s is longer than {DISCARD_ABOVE} s (failure = 5, from fail_at = {fail_at} s)"
                    )));
                }
                5 => {}
                _ => {
                    return Err(ModelError::Error(format!(
                        "failing at t = {t} s as asked (fail_at = {fail_at} s)"
                    )));
                }
            }
        }
        let x = exact_step(self.x, v.real(VR_U), v.real(VR_K), h);
        if !x.is_finite() {
            return Err(ModelError::Discard(format!(
                "x overflows ({x}) with k = {}",
                v.real(VR_K)
            )));
        }
        self.x = x;
        self.steps += 1;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_step_composes_to_the_closed_form() {
        let (k, h) = (0.7, 0.01);
        let mut x = 2.0;
        for _ in 0..1000 {
            x = exact_step(x, 0.0, k, h);
        }
        assert!((x - 2.0 * (-k * 10.0f64).exp()).abs() < 1e-14);
        // with a constant input the steady state is u / k
        let mut y = 0.0;
        for _ in 0..10000 {
            y = exact_step(y, 3.0, k, h);
        }
        assert!((y - 3.0 / k).abs() < 1e-12);
        // k = 0 integrates the input
        assert!((exact_step(1.0, 2.0, 0.0, 0.5) - 2.0).abs() < 1e-15);
    }

    #[test]
    fn table_is_well_formed() {
        let _ = Dahlquist::info();
    }
}
