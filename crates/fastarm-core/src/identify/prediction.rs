//! A model's torques against a log's, the validation of an identification on a log it was not
//! identified from `[docs/identification.md, validation]`.

/// The torques of a log, filtered, and as a model predicts them from its encoders, at the
/// identification equations' samples. An equation the identification leaves out (PAR2 near a
/// velocity reversal) is NaN in both series and does not count in the error.
#[derive(Debug, Clone, PartialEq)]
pub struct TorquePrediction {
    /// The equations' times (s): the half samples `t_k + T/2` of the kept samples.
    pub time: Vec<f64>,
    /// The filtered logged torque per joint (N m).
    pub measured: [Vec<f64>; 2],
    /// The model's torque per joint (N m).
    pub predicted: [Vec<f64>; 2],
    /// RMS(predicted − measured) / RMS(measured) per joint, over the equations that are not NaN.
    pub normalised_rms_error: [f64; 2],
}

impl TorquePrediction {
    /// The prediction of `predicted` against `measured` at `time`, with its errors.
    pub fn new(time: Vec<f64>, measured: [Vec<f64>; 2], predicted: [Vec<f64>; 2]) -> Self {
        let normalised_rms_error = std::array::from_fn(|i| {
            let pairs = || predicted[i].iter().zip(&measured[i]).filter(|(p, m)| !(p.is_nan() || m.is_nan()));
            let error: f64 = pairs().map(|(p, m)| (p - m).powi(2)).sum();
            let power: f64 = pairs().map(|(_, m)| m * m).sum();
            (error / power).sqrt()
        });
        Self { time, measured, predicted, normalised_rms_error }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_error_skips_left_out_equations_and_is_relative_to_the_measured_rms() {
        let nan = f64::NAN;
        let p = TorquePrediction::new(
            vec![0.0, 1.0, 2.0],
            [vec![3.0, nan, 4.0], vec![1.0, 1.0, 1.0]],
            [vec![3.0, 7.0, 4.0 + 0.5], vec![1.0, 1.0, 1.0]],
        );
        assert!((p.normalised_rms_error[0] - (0.25f64 / 25.0).sqrt()).abs() < 1e-15);
        assert_eq!(p.normalised_rms_error[1], 0.0);
    }
}
