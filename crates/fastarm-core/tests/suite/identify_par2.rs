//! PAR2's identifiable combinations from closed-loop logs of the Table I cycle: 3 cycles at
//! 2 kHz, 2¹⁷-count encoders through the gear, the torques held over each sample.

use fastarm_core::control::registry::ControllerSettings;
use fastarm_core::control::{DualModeConfig, ProportionalDerivativeConfig};
use fastarm_core::identify::least_squares::Method;
use fastarm_core::identify::par2::{PARAMETERS, Par2Log, identify_par2, predict_torque, true_combinations};
use fastarm_core::models::par2::{Par2Parameters, Par2Plant, Par2Simplified};
use fastarm_core::parameters::with_overrides;
use fastarm_core::sim::par2_closed_loop::{ClosedLoopSettings, run_closed_loop};
use fastarm_core::trajectory::{CycleSettings, PickAndPlaceCycle};

/// A log's times, angles and torques, and its plant.
type Recording = (Vec<f64>, [Vec<f64>; 2], [Vec<f64>; 2], Par2Plant);

/// The log columns `(t, q1, q2, τ1, τ2)` of `controller` on the plant `parameters`.
fn log(parameters: Par2Parameters, controller: ControllerSettings) -> Recording {
    let plant = Par2Plant::new(parameters).unwrap();
    let nominal = Par2Simplified::new(&Par2Parameters::default()).unwrap();
    let cycle = PickAndPlaceCycle::new(CycleSettings::default(), plant.geometry()).unwrap();
    let run = run_closed_loop(&plant, &nominal, &cycle, &controller, &ClosedLoopSettings::default()).unwrap();
    let column = |values: &[[f64; 2]], i: usize| values.iter().map(|v| v[i]).collect::<Vec<f64>>();
    let angles = [column(&run.measured_position, 0), column(&run.measured_position, 1)];
    let torque = [column(&run.torque, 0), column(&run.torque, 1)];
    (run.time, angles, torque, plant)
}

/// From three cycles, every combination within 3 % of the plant's (and within three of its standard deviations),
/// with PD and with the dual-mode controller, on the default plant and one with a heavier
/// platform and other frictions.
#[test]
fn three_cycles_identify_every_combination_within_three_percent() {
    let heavier = with_overrides(&Par2Parameters::default(), [("M_p", 0.05), ("f_v", 0.08), ("f_d", 0.4)]).unwrap();
    let controllers = [
        ControllerSettings::ProportionalDerivative(ProportionalDerivativeConfig::default()),
        ControllerSettings::DualMode(DualModeConfig::default()),
    ];
    for parameters in [Par2Parameters::default(), heavier] {
        for controller in &controllers {
            let (time, angles, torque, plant) = log(parameters, *controller);
            let log = Par2Log { time: &time, angles: [&angles[0], &angles[1]], torque: [&torque[0], &torque[1]] };
            let result = identify_par2(&log, &plant, Method::WeightedLeastSquares, None).unwrap();
            let truth = true_combinations(&plant);
            for (p, name) in PARAMETERS.iter().enumerate() {
                let error = result.fit.values[p] / truth[p] - 1.0;
                println!(
                    "{name}: {} vs {} ({:+.3} %, std {:.3} %)",
                    result.fit.values[p],
                    truth[p],
                    100.0 * error,
                    100.0 * result.fit.std(p) / truth[p]
                );
                assert!(error.abs() < 0.03, "{name}: {} vs {}", result.fit.values[p], truth[p]);
                assert!((result.fit.values[p] - truth[p]).abs() < 3.0 * result.fit.std(p), "{name}: outside 3 sigma");
            }
            // Mapped back with the true M2, the named parameters come back.
            let named = result.parameters(&parameters).unwrap();
            assert!((named.platform_mass / parameters.platform_mass - 1.0).abs() < 0.1);
        }
    }
}

/// The plant's own combinations predict its logged torques to within 2 % (what is left is the
/// filter and the differences), the identified ones at least as well, and the nominal ones of a
/// heavier, more viscous plant several times worse; the equations left out near velocity
/// reversals are NaN in both series, and only there.
#[test]
fn the_plants_combinations_predict_its_torques_and_the_nominal_ones_do_not() {
    let heavier = with_overrides(&Par2Parameters::default(), [("M_p", 0.05), ("f_v", 0.08), ("f_d", 0.4)]).unwrap();
    let pd = ControllerSettings::ProportionalDerivative(ProportionalDerivativeConfig::default());
    let (time, angles, torque, plant) = log(heavier, pd);
    let log = Par2Log { time: &time, angles: [&angles[0], &angles[1]], torque: [&torque[0], &torque[1]] };
    let identified = identify_par2(&log, &plant, Method::WeightedLeastSquares, None).unwrap();
    let values: [f64; 5] = std::array::from_fn(|p| identified.fit.values[p]);
    let nominal = true_combinations(&Par2Plant::new(Par2Parameters::default()).unwrap());
    let [truth, fit, default] = [true_combinations(&plant), values, nominal]
        .map(|v| predict_torque(&log, &plant, &v, Some(identified.cutoff)).unwrap());
    for i in 0..2 {
        println!(
            "joint {}: truth {:.4}, identified {:.4}, nominal {:.4}",
            i + 1,
            truth.normalised_rms_error[i],
            fit.normalised_rms_error[i],
            default.normalised_rms_error[i]
        );
        assert!(truth.normalised_rms_error[i] < 0.02);
        assert!(fit.normalised_rms_error[i] <= 1.05 * truth.normalised_rms_error[i]);
        assert!(default.normalised_rms_error[i] > 3.0 * truth.normalised_rms_error[i]);
        let left_out = truth.predicted[i].iter().filter(|v| v.is_nan()).count();
        assert_eq!(truth.time.len(), left_out + identified.fit.blocks[i].rows);
        assert!(truth.predicted[i].iter().zip(&truth.measured[i]).all(|(p, m)| p.is_nan() == m.is_nan()));
    }
}
