/* C test of the fastarm C ABI: a filter run, reset, and every kind of bad call. Linked once
 * against the shared and once against the static library (make test-c). */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "fastarm.h"

static int checks = 0, failures = 0;
#define CHECK(condition)                                                               \
    do {                                                                               \
        ++checks;                                                                      \
        if (!(condition)) {                                                            \
            fprintf(stderr, "%s:%d: check failed: %s (%s)\n", __FILE__, __LINE__, #condition, \
                    fastarm_last_error_message());                                     \
            ++failures;                                                                \
        }                                                                              \
    } while (0)

static const double U[2] = {2.0, 5.0};

/* Field by field: a struct's padding bytes are indeterminate, so memcmp of whole structs is wrong. */
static int same_estimate(const FastarmFiveBarEstimate *a, const FastarmFiveBarEstimate *b) {
    return a->time == b->time && memcmp(a->mean, b->mean, sizeof a->mean) == 0 &&
           memcmp(a->standard_deviation, b->standard_deviation, sizeof a->standard_deviation) == 0 &&
           a->normalised_innovation_squared == b->normalised_innovation_squared && a->rows_used == b->rows_used &&
           a->repairs == b->repairs && a->skipped_updates == b->skipped_updates &&
           a->rejected_components == b->rejected_components;
}

/* Steps an estimator over a noise-free resting measurement and returns the final estimate. */
static FastarmFiveBarEstimate run(FastarmFiveBarEstimator *e, int steps) {
    FastarmFiveBarEstimate out;
    memset(&out, 0, sizeof out);
    for (int k = 0; k < steps; ++k) {
        double z[4] = {1.5707963267948966, 3.141592653589793, 0.0, 0.0};
        CHECK(fastarm_fivebar_estimator_step(e, 0.014 * k, z, 4, U, 2) == FASTARM_STATUS_OK);
    }
    CHECK(fastarm_fivebar_estimator_read(e, &out) == FASTARM_STATUS_OK);
    return out;
}

static void the_registry_lists_the_names_a_config_takes(void) {
    CHECK(strcmp(fastarm_filter_name(0), "ekf") == 0 && strcmp(fastarm_filter_name(1), "ukf") == 0);
    CHECK(strcmp(fastarm_filter_name(2), "ukf-additive") == 0 && strcmp(fastarm_filter_name(3), "iekf") == 0);
    CHECK(strcmp(fastarm_filter_name(4), "sr-ukf") == 0 && strcmp(fastarm_filter_name(5), "sr-ukf-additive") == 0);
    CHECK(fastarm_filter_name(6) == NULL);
    CHECK(fastarm_filter_description(0) != NULL && fastarm_filter_description(6) == NULL);
    CHECK(strcmp(fastarm_formulation_name(1), "consistent") == 0 && fastarm_formulation_name(2) == NULL);
    CHECK(strcmp(fastarm_repair_name(3), "nearest") == 0 && fastarm_repair_name(4) == NULL);
    CHECK(strcmp(fastarm_initialisation_name(1), "first-measurement") == 0);
    FastarmFiveBarEstimatorConfig config;
    CHECK(fastarm_fivebar_estimator_default_config(&config) == FASTARM_STATUS_OK);
    CHECK(strcmp(config.filter, "ukf") == 0 && strcmp(config.formulation, "consistent") == 0);
    CHECK(strcmp(config.repair, "jitter") == 0 && strcmp(config.initialisation, "paper") == 0);
}

static void every_filter_runs_and_reset_repeats_it(void) {
    for (size_t filter = 0; fastarm_filter_name(filter) != NULL; ++filter) {
        for (size_t formulation = 0; fastarm_formulation_name(formulation) != NULL; ++formulation) {
            FastarmFiveBarEstimatorConfig config;
            CHECK(fastarm_fivebar_estimator_default_config(&config) == FASTARM_STATUS_OK);
            config.filter = fastarm_filter_name(filter);
            config.formulation = fastarm_formulation_name(formulation);
            FastarmFiveBarEstimator *e = NULL;
            CHECK(fastarm_fivebar_estimator_create(&config, &e) == FASTARM_STATUS_OK && e != NULL);
            FastarmFiveBarEstimate first = run(e, 20);
            CHECK(fabs(first.time - 0.014 * 19) < 1e-15);
            for (int q = 0; q < FASTARM_FIVEBAR_QUANTITIES; ++q)
                CHECK(isfinite(first.mean[q]) && first.standard_deviation[q] >= 0.0);
            CHECK(first.rows_used == 4 && isfinite(first.normalised_innovation_squared));
            CHECK(fastarm_fivebar_estimator_reset(e) == FASTARM_STATUS_OK);
            FastarmFiveBarEstimate again = run(e, 20);
            CHECK(memcmp(first.mean, again.mean, sizeof first.mean) == 0);
            fastarm_fivebar_estimator_destroy(e);
        }
    }
}

static void bad_calls_return_codes_and_leave_the_estimator_unchanged(void) {
    FastarmFiveBarEstimatorConfig config;
    fastarm_fivebar_estimator_default_config(&config);
    FastarmFiveBarEstimator *e = NULL;
    double z[4] = {1.5, 3.1, 0.0, 0.0};
    double nan_u[2] = {NAN, 5.0};
    CHECK(fastarm_fivebar_estimator_create(NULL, &e) == FASTARM_STATUS_NULL_POINTER);
    CHECK(strstr(fastarm_last_error_message(), "config") != NULL);
    CHECK(fastarm_fivebar_estimator_create(&config, NULL) == FASTARM_STATUS_NULL_POINTER);
    CHECK(fastarm_fivebar_estimator_default_config(NULL) == FASTARM_STATUS_NULL_POINTER);

    FastarmFiveBarEstimatorConfig bad = config;
    bad.filter = "kalman";
    CHECK(fastarm_fivebar_estimator_create(&bad, &e) == FASTARM_STATUS_INPUT_ERROR);
    CHECK(strstr(fastarm_last_error_message(), "unknown filter 'kalman'") != NULL);
    bad.filter = NULL;
    CHECK(fastarm_fivebar_estimator_create(&bad, &e) == FASTARM_STATUS_NULL_POINTER);
    bad = config;
    bad.alpha = NAN;
    CHECK(fastarm_fivebar_estimator_create(&bad, &e) == FASTARM_STATUS_INPUT_ERROR);
    bad = config;
    double short_x0[3] = {0, 0, 0};
    bad.initial_state = short_x0;
    bad.initial_state_len = 3;
    CHECK(fastarm_fivebar_estimator_create(&bad, &e) == FASTARM_STATUS_WRONG_SIZE);
    bad = config;
    double negative_r[16] = {-1, 0, 0, 0, 0, -1, 0, 0, 0, 0, -1, 0, 0, 0, 0, -1};
    bad.measurement_noise = negative_r;
    bad.measurement_noise_len = 16;
    CHECK(fastarm_fivebar_estimator_create(&bad, &e) == FASTARM_STATUS_INPUT_ERROR);

    CHECK(fastarm_fivebar_estimator_create(&config, &e) == FASTARM_STATUS_OK);
    FastarmFiveBarEstimate out;
    CHECK(fastarm_fivebar_estimator_read(e, &out) == FASTARM_STATUS_INPUT_ERROR); /* no step yet */
    CHECK(fastarm_fivebar_estimator_step(NULL, 0.0, z, 4, U, 2) == FASTARM_STATUS_NULL_POINTER);
    CHECK(fastarm_fivebar_estimator_step(e, 0.0, NULL, 4, U, 2) == FASTARM_STATUS_NULL_POINTER);
    CHECK(fastarm_fivebar_estimator_step(e, 0.0, z, 3, U, 2) == FASTARM_STATUS_WRONG_SIZE);
    CHECK(fastarm_fivebar_estimator_step(e, NAN, z, 4, U, 2) == FASTARM_STATUS_INPUT_ERROR);
    CHECK(fastarm_fivebar_estimator_step(e, 0.0, z, 4, nan_u, 2) == FASTARM_STATUS_INPUT_ERROR);
    CHECK(fastarm_fivebar_estimator_step(e, 0.0, z, 4, U, 2) == FASTARM_STATUS_OK);
    CHECK(fastarm_fivebar_estimator_read(e, &out) == FASTARM_STATUS_OK);
    FastarmFiveBarEstimate before = out;
    CHECK(fastarm_fivebar_estimator_step(e, 0.0, z, 4, U, 2) == FASTARM_STATUS_INPUT_ERROR); /* same time */
    CHECK(strstr(fastarm_last_error_message(), "not greater") != NULL);
    double inf_z[4] = {INFINITY, 0, 0, 0};
    CHECK(fastarm_fivebar_estimator_step(e, 0.014, inf_z, 4, U, 2) == FASTARM_STATUS_INPUT_ERROR);
    CHECK(fastarm_fivebar_estimator_read(e, &out) == FASTARM_STATUS_OK);
    CHECK(same_estimate(&before, &out));
    double missing[4] = {NAN, NAN, NAN, NAN};
    CHECK(fastarm_fivebar_estimator_step(e, 0.014, missing, 4, U, 2) == FASTARM_STATUS_OK);
    CHECK(fastarm_fivebar_estimator_read(e, &out) == FASTARM_STATUS_OK);
    CHECK(out.skipped_updates == 1 && out.rows_used == 0);
    CHECK(fastarm_fivebar_estimator_read(e, NULL) == FASTARM_STATUS_NULL_POINTER);
    CHECK(fastarm_fivebar_estimator_reset(NULL) == FASTARM_STATUS_NULL_POINTER);
    fastarm_fivebar_estimator_destroy(e);
    fastarm_fivebar_estimator_destroy(NULL);
}

/* The PAR2 controller with its observer: a closed loop in C, reset, and every kind of bad call. */
static int same_par2_state(const FastarmPar2ControllerState *a, const FastarmPar2ControllerState *b) {
    return a->steps == b->steps && memcmp(a->estimated_position, b->estimated_position, sizeof a->estimated_position) == 0 &&
           memcmp(a->estimated_velocity, b->estimated_velocity, sizeof a->estimated_velocity) == 0 &&
           memcmp(a->parameter_deviation, b->parameter_deviation, sizeof a->parameter_deviation) == 0 &&
           memcmp(a->commanded_torque, b->commanded_torque, sizeof a->commanded_torque) == 0 &&
           memcmp(a->torque, b->torque, sizeof a->torque) == 0 && a->saturations == b->saturations &&
           a->projections == b->projections;
}

static int same_plant_state(const FastarmPar2PlantState *a, const FastarmPar2PlantState *b) {
    return a->time == b->time && memcmp(a->position, b->position, sizeof a->position) == 0 &&
           memcmp(a->velocity, b->velocity, sizeof a->velocity) == 0;
}

/* Runs reference, controller and plant for `steps` periods from the reference's start; returns
 * the largest tracking error (rad) and the largest |torque| (N m), and the final torque. */
static void run_par2(FastarmPar2Controller *c, FastarmPar2Plant *p, FastarmPar2Reference *r, int steps,
                     double *largest_error, double *largest_torque, double last_torque[2]) {
    double q_d[2], dq_d[2], ddq_d[2], torque[2] = {0.0, 0.0};
    FastarmPar2PlantState plant;
    *largest_error = 0.0;
    *largest_torque = 0.0;
    CHECK(fastarm_par2_reference_evaluate(r, 0.0, q_d, 2, dq_d, 2, ddq_d, 2) == FASTARM_STATUS_OK);
    CHECK(fastarm_par2_plant_reset(p, q_d, 2) == FASTARM_STATUS_OK);
    CHECK(fastarm_par2_controller_reset(c, q_d, 2) == FASTARM_STATUS_OK);
    for (int k = 0; k < steps; ++k) {
        int ok = fastarm_par2_reference_evaluate(r, k * FASTARM_PAR2_SAMPLE_PERIOD, q_d, 2, dq_d, 2, ddq_d, 2) ==
                     FASTARM_STATUS_OK &&
                 fastarm_par2_plant_read(p, &plant) == FASTARM_STATUS_OK &&
                 fastarm_par2_controller_step(c, plant.position, 2, q_d, 2, dq_d, 2, ddq_d, 2, torque, 2) ==
                     FASTARM_STATUS_OK &&
                 fastarm_par2_plant_step(p, torque, 2) == FASTARM_STATUS_OK;
        if (!ok) {
            CHECK(ok);
            return;
        }
        for (int j = 0; j < FASTARM_PAR2_JOINTS; ++j) {
            *largest_error = fmax(*largest_error, fabs(plant.position[j] - q_d[j]));
            *largest_torque = fmax(*largest_torque, fabs(torque[j]));
        }
    }
    last_torque[0] = torque[0];
    last_torque[1] = torque[1];
}

static void par2_loop_tracks_the_cycle_and_reset_repeats_it(void) {
    const double degree = 3.141592653589793 / 180.0;
    FastarmPar2Reference *r = NULL;
    CHECK(fastarm_par2_reference_create(2, &r) == FASTARM_STATUS_OK && r != NULL);
    double duration = 0.0, q0[2], dq0[2], ddq0[2];
    CHECK(fastarm_par2_reference_duration(r, &duration) == FASTARM_STATUS_OK && fabs(duration - 0.8) < 1e-12);
    CHECK(fastarm_par2_reference_evaluate(r, 0.0, q0, 2, dq0, 2, ddq0, 2) == FASTARM_STATUS_OK);
    FastarmPar2Plant *p = NULL;
    CHECK(fastarm_par2_plant_create(q0, 2, &p) == FASTARM_STATUS_OK && p != NULL);
    /* Controllers pd, dm, dm_table2; the observers model-based and linear (the third velocity source, exact, is refused). */
    const double largest_error_degrees[3] = {5.0, 2.0, 3.0}; /* measured: 3.7, 1.3, 2.3 */
    CHECK(strcmp(fastarm_controller_name(2), "dm_table2") == 0 && fastarm_controller_name(3) == NULL);
    CHECK(strcmp(fastarm_velocity_source_name(2), "exact") == 0 && fastarm_velocity_source_name(3) == NULL);
    for (size_t i = 0; i < 3; ++i) {
        for (size_t observer = 0; observer < 2; ++observer) {
            FastarmPar2ControllerConfig config;
            CHECK(fastarm_par2_controller_default_config(&config) == FASTARM_STATUS_OK);
            CHECK(strcmp(config.controller, "dm") == 0 && strcmp(config.observer, "model-based") == 0);
            CHECK(config.torque_limit == 483.0);
            config.controller = fastarm_controller_name(i);
            config.observer = fastarm_velocity_source_name(observer);
            FastarmPar2Controller *c = NULL;
            CHECK(fastarm_par2_controller_create(&config, &c) == FASTARM_STATUS_OK && c != NULL);
            double error, torque, last[2], again_last[2];
            run_par2(c, p, r, 1000, &error, &torque, last); /* 0.5 s of the 20 G cycle from rest */
            CHECK(torque <= config.torque_limit && torque > 0.0);
            FastarmPar2ControllerState state, again;
            CHECK(fastarm_par2_controller_read(c, &state) == FASTARM_STATUS_OK && state.steps == 1000);
            if (observer == 0) { /* model-based */
                /* The linear observer lags at 20 G; with the model-based one every controller tracks. */
                CHECK(error < largest_error_degrees[i] * degree);
                CHECK(state.saturations == 0);
            }
            CHECK(memcmp(state.torque, last, sizeof last) == 0);
            CHECK(isfinite(state.estimated_velocity[0]) && isfinite(state.estimated_velocity[1]));
            if (i == 0) /* pd */
                CHECK(state.parameter_deviation[0] == 0.0 && state.parameter_deviation[3] == 0.0);
            else
                CHECK(state.parameter_deviation[0] != 0.0);
            run_par2(c, p, r, 1000, &error, &torque, again_last); /* reset: the same run again */
            CHECK(fastarm_par2_controller_read(c, &again) == FASTARM_STATUS_OK);
            CHECK(same_par2_state(&state, &again));
            fastarm_par2_controller_destroy(c);
        }
    }
    /* A torque limit below the loop's needs is applied and counted. */
    FastarmPar2ControllerConfig config;
    fastarm_par2_controller_default_config(&config);
    config.torque_limit = 0.5;
    FastarmPar2Controller *c = NULL;
    CHECK(fastarm_par2_controller_create(&config, &c) == FASTARM_STATUS_OK);
    double error, torque, last[2];
    run_par2(c, p, r, 100, &error, &torque, last);
    FastarmPar2ControllerState state;
    CHECK(fastarm_par2_controller_read(c, &state) == FASTARM_STATUS_OK);
    CHECK(torque <= 0.5 && state.saturations > 0);
    fastarm_par2_controller_destroy(c);
    fastarm_par2_plant_destroy(p);
    fastarm_par2_reference_destroy(r);
}

static void par2_bad_calls_return_codes_and_leave_the_state_unchanged(void) {
    FastarmPar2ControllerConfig config, bad;
    FastarmPar2Controller *c = NULL;
    CHECK(fastarm_par2_controller_default_config(NULL) == FASTARM_STATUS_NULL_POINTER);
    CHECK(fastarm_par2_controller_default_config(&config) == FASTARM_STATUS_OK);
    CHECK(fastarm_par2_controller_create(NULL, &c) == FASTARM_STATUS_NULL_POINTER);
    CHECK(strstr(fastarm_last_error_message(), "config") != NULL);
    CHECK(fastarm_par2_controller_create(&config, NULL) == FASTARM_STATUS_NULL_POINTER);
    bad = config;
    bad.controller = "lqr";
    CHECK(fastarm_par2_controller_create(&bad, &c) == FASTARM_STATUS_INPUT_ERROR);
    CHECK(strstr(fastarm_last_error_message(), "unknown controller 'lqr'") != NULL);
    bad = config;
    bad.observer = "kalman";
    CHECK(fastarm_par2_controller_create(&bad, &c) == FASTARM_STATUS_INPUT_ERROR);
    bad.observer = "exact";
    CHECK(fastarm_par2_controller_create(&bad, &c) == FASTARM_STATUS_INPUT_ERROR);
    CHECK(strstr(fastarm_last_error_message(), "no plant state") != NULL);
    bad.observer = NULL;
    CHECK(fastarm_par2_controller_create(&bad, &c) == FASTARM_STATUS_NULL_POINTER);
    bad = config;
    bad.torque_limit = NAN;
    CHECK(fastarm_par2_controller_create(&bad, &c) == FASTARM_STATUS_INPUT_ERROR);
    bad.torque_limit = -1.0;
    CHECK(fastarm_par2_controller_create(&bad, &c) == FASTARM_STATUS_PARAMETER_ERROR);
    bad = config;
    bad.adaptation_gain = NAN;
    CHECK(fastarm_par2_controller_create(&bad, &c) == FASTARM_STATUS_INPUT_ERROR);
    bad = config;
    bad.parameter_bound = INFINITY;
    CHECK(fastarm_par2_controller_create(&bad, &c) == FASTARM_STATUS_INPUT_ERROR);
    bad.parameter_bound = 0.0;
    CHECK(fastarm_par2_controller_create(&bad, &c) == FASTARM_STATUS_PARAMETER_ERROR);
    CHECK(c == NULL);
    CHECK(fastarm_par2_controller_create(&config, &c) == FASTARM_STATUS_OK);

    double q[2] = {-2.9, -1.1}, q_d[2] = {-2.91, -1.1}, zero[2] = {0.0, 0.0}, torque[2];
    double nan2[2] = {NAN, 0.0}, inf2[2] = {0.0, -INFINITY};
    CHECK(fastarm_par2_controller_step(c, q, 2, q_d, 2, zero, 2, zero, 2, torque, 2) == FASTARM_STATUS_OK);
    FastarmPar2ControllerState before, after;
    CHECK(fastarm_par2_controller_read(c, &before) == FASTARM_STATUS_OK && before.steps == 1);
    double untouched[2] = {7.0, 7.0};
    CHECK(fastarm_par2_controller_step(NULL, q, 2, q_d, 2, zero, 2, zero, 2, untouched, 2) == FASTARM_STATUS_NULL_POINTER);
    CHECK(fastarm_par2_controller_step(c, NULL, 2, q_d, 2, zero, 2, zero, 2, untouched, 2) == FASTARM_STATUS_NULL_POINTER);
    CHECK(strstr(fastarm_last_error_message(), "q_measured") != NULL);
    CHECK(fastarm_par2_controller_step(c, q, 2, NULL, 2, zero, 2, zero, 2, untouched, 2) == FASTARM_STATUS_NULL_POINTER);
    CHECK(fastarm_par2_controller_step(c, q, 2, q_d, 2, NULL, 2, zero, 2, untouched, 2) == FASTARM_STATUS_NULL_POINTER);
    CHECK(fastarm_par2_controller_step(c, q, 2, q_d, 2, zero, 2, NULL, 2, untouched, 2) == FASTARM_STATUS_NULL_POINTER);
    CHECK(fastarm_par2_controller_step(c, q, 2, q_d, 2, zero, 2, zero, 2, NULL, 2) == FASTARM_STATUS_NULL_POINTER);
    CHECK(fastarm_par2_controller_step(c, q, 1, q_d, 2, zero, 2, zero, 2, untouched, 2) == FASTARM_STATUS_WRONG_SIZE);
    CHECK(fastarm_par2_controller_step(c, q, 2, q_d, 3, zero, 2, zero, 2, untouched, 2) == FASTARM_STATUS_WRONG_SIZE);
    CHECK(fastarm_par2_controller_step(c, q, 2, q_d, 2, zero, 0, zero, 2, untouched, 2) == FASTARM_STATUS_WRONG_SIZE);
    CHECK(fastarm_par2_controller_step(c, q, 2, q_d, 2, zero, 2, zero, 4, untouched, 2) == FASTARM_STATUS_WRONG_SIZE);
    CHECK(fastarm_par2_controller_step(c, q, 2, q_d, 2, zero, 2, zero, 2, untouched, 1) == FASTARM_STATUS_WRONG_SIZE);
    CHECK(strstr(fastarm_last_error_message(), "torque_out") != NULL);
    CHECK(fastarm_par2_controller_step(c, nan2, 2, q_d, 2, zero, 2, zero, 2, untouched, 2) == FASTARM_STATUS_INPUT_ERROR);
    CHECK(fastarm_par2_controller_step(c, q, 2, nan2, 2, zero, 2, zero, 2, untouched, 2) == FASTARM_STATUS_INPUT_ERROR);
    CHECK(fastarm_par2_controller_step(c, q, 2, q_d, 2, inf2, 2, zero, 2, untouched, 2) == FASTARM_STATUS_INPUT_ERROR);
    CHECK(fastarm_par2_controller_step(c, q, 2, q_d, 2, zero, 2, nan2, 2, untouched, 2) == FASTARM_STATUS_INPUT_ERROR);
    CHECK(strstr(fastarm_last_error_message(), "must be finite") != NULL);
    CHECK(untouched[0] == 7.0 && untouched[1] == 7.0);
    CHECK(fastarm_par2_controller_reset(NULL, q, 2) == FASTARM_STATUS_NULL_POINTER);
    CHECK(fastarm_par2_controller_reset(c, NULL, 2) == FASTARM_STATUS_NULL_POINTER);
    CHECK(fastarm_par2_controller_reset(c, q, 3) == FASTARM_STATUS_WRONG_SIZE);
    CHECK(fastarm_par2_controller_reset(c, nan2, 2) == FASTARM_STATUS_INPUT_ERROR);
    CHECK(fastarm_par2_controller_read(c, &after) == FASTARM_STATUS_OK);
    CHECK(same_par2_state(&before, &after));
    CHECK(fastarm_par2_controller_read(NULL, &after) == FASTARM_STATUS_NULL_POINTER);
    CHECK(fastarm_par2_controller_read(c, NULL) == FASTARM_STATUS_NULL_POINTER);
    CHECK(fastarm_par2_controller_reset(c, q, 2) == FASTARM_STATUS_OK);
    CHECK(fastarm_par2_controller_read(c, &after) == FASTARM_STATUS_OK);
    CHECK(after.steps == 0 && after.estimated_position[0] == q[0] && after.estimated_velocity[1] == 0.0);
    fastarm_par2_controller_destroy(c);
    fastarm_par2_controller_destroy(NULL);

    FastarmPar2Plant *p = NULL;
    double far[2] = {3.0, -3.0};
    CHECK(fastarm_par2_plant_create(NULL, 2, &p) == FASTARM_STATUS_NULL_POINTER);
    CHECK(fastarm_par2_plant_create(q, 1, &p) == FASTARM_STATUS_WRONG_SIZE);
    CHECK(fastarm_par2_plant_create(nan2, 2, &p) == FASTARM_STATUS_INPUT_ERROR);
    CHECK(fastarm_par2_plant_create(far, 2, &p) == FASTARM_STATUS_GEOMETRY_ERROR);
    CHECK(fastarm_par2_plant_create(q, 2, NULL) == FASTARM_STATUS_NULL_POINTER);
    CHECK(p == NULL);
    CHECK(fastarm_par2_plant_create(q, 2, &p) == FASTARM_STATUS_OK);
    CHECK(fastarm_par2_plant_step(p, zero, 2) == FASTARM_STATUS_OK);
    FastarmPar2PlantState plant_before, plant_after;
    CHECK(fastarm_par2_plant_read(p, &plant_before) == FASTARM_STATUS_OK && plant_before.time == FASTARM_PAR2_SAMPLE_PERIOD);
    CHECK(fastarm_par2_plant_step(NULL, zero, 2) == FASTARM_STATUS_NULL_POINTER);
    CHECK(fastarm_par2_plant_step(p, NULL, 2) == FASTARM_STATUS_NULL_POINTER);
    CHECK(fastarm_par2_plant_step(p, zero, 3) == FASTARM_STATUS_WRONG_SIZE);
    CHECK(fastarm_par2_plant_step(p, nan2, 2) == FASTARM_STATUS_INPUT_ERROR);
    CHECK(fastarm_par2_plant_step(p, inf2, 2) == FASTARM_STATUS_INPUT_ERROR);
    CHECK(fastarm_par2_plant_reset(p, far, 2) == FASTARM_STATUS_GEOMETRY_ERROR);
    CHECK(fastarm_par2_plant_reset(p, NULL, 2) == FASTARM_STATUS_NULL_POINTER);
    CHECK(fastarm_par2_plant_reset(NULL, q, 2) == FASTARM_STATUS_NULL_POINTER);
    CHECK(fastarm_par2_plant_read(p, &plant_after) == FASTARM_STATUS_OK);
    CHECK(same_plant_state(&plant_before, &plant_after));
    CHECK(fastarm_par2_plant_read(p, NULL) == FASTARM_STATUS_NULL_POINTER);
    CHECK(fastarm_par2_plant_read(NULL, &plant_after) == FASTARM_STATUS_NULL_POINTER);
    fastarm_par2_plant_destroy(p);
    fastarm_par2_plant_destroy(NULL);

    FastarmPar2Reference *r = NULL;
    CHECK(fastarm_par2_reference_create(0, &r) == FASTARM_STATUS_INPUT_ERROR);
    CHECK(fastarm_par2_reference_create(1, NULL) == FASTARM_STATUS_NULL_POINTER);
    CHECK(r == NULL);
    CHECK(fastarm_par2_reference_create(1, &r) == FASTARM_STATUS_OK);
    double a[2] = {7.0, 7.0}, b[2] = {7.0, 7.0}, d[2] = {7.0, 7.0}, duration;
    CHECK(fastarm_par2_reference_evaluate(NULL, 0.0, a, 2, b, 2, d, 2) == FASTARM_STATUS_NULL_POINTER);
    CHECK(fastarm_par2_reference_evaluate(r, 0.0, NULL, 2, b, 2, d, 2) == FASTARM_STATUS_NULL_POINTER);
    CHECK(fastarm_par2_reference_evaluate(r, 0.0, a, 2, NULL, 2, d, 2) == FASTARM_STATUS_NULL_POINTER);
    CHECK(fastarm_par2_reference_evaluate(r, 0.0, a, 2, b, 2, NULL, 2) == FASTARM_STATUS_NULL_POINTER);
    CHECK(fastarm_par2_reference_evaluate(r, 0.0, a, 2, b, 1, d, 2) == FASTARM_STATUS_WRONG_SIZE);
    CHECK(fastarm_par2_reference_evaluate(r, NAN, a, 2, b, 2, d, 2) == FASTARM_STATUS_INPUT_ERROR);
    CHECK(fastarm_par2_reference_evaluate(r, -0.1, a, 2, b, 2, d, 2) == FASTARM_STATUS_INPUT_ERROR);
    CHECK(fastarm_par2_reference_evaluate(r, INFINITY, a, 2, b, 2, d, 2) == FASTARM_STATUS_INPUT_ERROR);
    CHECK(a[0] == 7.0 && b[1] == 7.0 && d[0] == 7.0);
    CHECK(fastarm_par2_reference_evaluate(r, 5.0, a, 2, b, 2, d, 2) == FASTARM_STATUS_OK); /* after the end: at rest */
    CHECK(b[0] == 0.0 && b[1] == 0.0 && d[0] == 0.0);
    CHECK(fastarm_par2_reference_duration(r, NULL) == FASTARM_STATUS_NULL_POINTER);
    CHECK(fastarm_par2_reference_duration(NULL, &duration) == FASTARM_STATUS_NULL_POINTER);
    fastarm_par2_reference_destroy(r);
    fastarm_par2_reference_destroy(NULL);
}

/* The default sine about the paper's x0 with its four derivatives. */
static void fivebar_sine(double t, double reference[10]) {
    const double centre[2] = {1.5707963267948966, 3.141592653589793}, a = 0.5, w = 3.141592653589793;
    double s = sin(w * t), c = cos(w * t);
    const double phase[5] = {s, c, -s, -c, s};
    for (int k = 0; k < 5; ++k)
        for (int j = 0; j < 2; ++j) reference[2 * k + j] = (k == 0 ? centre[j] : 0.0) + a * pow(w, k) * phase[k];
}

static void fivebar_loop_tracks_the_sine_with_every_controller(void) {
    CHECK(strcmp(fastarm_fivebar_controller_name(0), "feedback-linearization") == 0);
    CHECK(strcmp(fastarm_fivebar_state_source_name(1), "ekf") == 0);
    CHECK(strcmp(fastarm_fivebar_state_source_name(5), "high-gain-observer") == 0);
    CHECK(fastarm_fivebar_state_source_name(6) == NULL);
    for (size_t i = 0; fastarm_fivebar_controller_name(i) != NULL; ++i) {
        FastarmFiveBarControllerConfig config;
        CHECK(fastarm_fivebar_controller_default_config(&config) == FASTARM_STATUS_OK);
        config.controller = fastarm_fivebar_controller_name(i);
        FastarmFiveBarController *c = NULL;
        FastarmFiveBarPlant *p = NULL;
        double reference[10], x[8], torque[2], largest = 0.0;
        fivebar_sine(0.0, reference);
        CHECK(fastarm_fivebar_controller_create(&config, &c) == FASTARM_STATUS_OK);
        CHECK(fastarm_fivebar_plant_create(reference, 2, config.sample_period, &p) == FASTARM_STATUS_OK);
        for (int k = 0; k < 3000; ++k) {
            double t = k * config.sample_period;
            fivebar_sine(t, reference);
            CHECK(fastarm_fivebar_plant_read(p, x, 8) == FASTARM_STATUS_OK);
            double readings[6] = {x[0], x[1], NAN, NAN, x[4], x[5]};
            if (fastarm_fivebar_controller_step(c, readings, 6, reference, 10, torque, 2) != FASTARM_STATUS_OK ||
                fastarm_fivebar_plant_step(p, torque, 2) != FASTARM_STATUS_OK) {
                CHECK(0);
                break;
            }
            if (t > 2.0) largest = fmax(largest, fmax(fabs(x[0] - reference[0]), fabs(x[1] - reference[1])));
        }
        FastarmFiveBarControllerState state;
        CHECK(fastarm_fivebar_controller_read(c, &state) == FASTARM_STATUS_OK && state.steps == 3000);
        /* Feedback linearisation holds the link within a milliradian; the PDs within 0.5 rad. */
        int linearized = strncmp(config.controller, "feedback-linearization", 22) == 0;
        CHECK(largest < (linearized ? 1e-3 : 0.5));
        CHECK(isfinite(state.estimate[10]) && isfinite(state.estimate[11]));
        fastarm_fivebar_plant_destroy(p);
        fastarm_fivebar_controller_destroy(c);
    }
}

static void fivebar_bad_calls_return_codes(void) {
    FastarmFiveBarControllerConfig config, bad;
    FastarmFiveBarController *c = NULL;
    CHECK(fastarm_fivebar_controller_default_config(&config) == FASTARM_STATUS_OK);
    bad = config;
    bad.states = "true";
    CHECK(fastarm_fivebar_controller_create(&bad, &c) == FASTARM_STATUS_INPUT_ERROR);
    CHECK(strstr(fastarm_last_error_message(), "no plant state") != NULL);
    bad = config;
    bad.controller = NULL;
    CHECK(fastarm_fivebar_controller_create(&bad, &c) == FASTARM_STATUS_NULL_POINTER);
    bad = config;
    bad.sample_period = -1.0;
    CHECK(fastarm_fivebar_controller_create(&bad, &c) == FASTARM_STATUS_INPUT_ERROR);
    CHECK(fastarm_fivebar_controller_create(&config, &c) == FASTARM_STATUS_OK);
    double readings[6] = {0}, reference[10] = {0}, torque[2] = {7.0, 7.0};
    CHECK(fastarm_fivebar_controller_step(c, readings, 6, reference, 9, torque, 2) == FASTARM_STATUS_WRONG_SIZE);
    CHECK(fastarm_fivebar_controller_step(NULL, readings, 6, reference, 10, torque, 2) == FASTARM_STATUS_NULL_POINTER);
    CHECK(torque[0] == 7.0);
    double nan_q0[2] = {NAN, 0.0};
    CHECK(fastarm_fivebar_controller_reset(c, nan_q0, 2) == FASTARM_STATUS_INPUT_ERROR);
    fastarm_fivebar_controller_destroy(c);
}

/* An arm from its URDF (run from the repository's root, as make test-c does): its sizes and names,
 * a run at rest under the gravity torque (the estimate stays there), and the bad calls. */
static void the_arm_estimator_runs_from_a_urdf(void) {
    FastarmArmEstimatorConfig config;
    CHECK(fastarm_arm_estimator_default_config(&config) == FASTARM_STATUS_OK);
    CHECK(strcmp(config.filter, "ekf") == 0 && strcmp(config.initialisation, "first-measurement") == 0);
    FastarmArmEstimator *e = NULL;
    CHECK(fastarm_arm_estimator_create(&config, &e) == FASTARM_STATUS_NULL_POINTER && e == NULL);
    config.urdf_path = "examples/robots/missing.urdf";
    CHECK(fastarm_arm_estimator_create(&config, &e) == FASTARM_STATUS_INPUT_ERROR);
    CHECK(strstr(fastarm_last_error_message(), "missing.urdf") != NULL);
    config.urdf_path = "examples/robots/arm3.urdf";
    config.elasticity_path = "examples/robots/arm3_elasticity.toml";
    CHECK(fastarm_arm_estimator_create(&config, &e) == FASTARM_STATUS_OK && e != NULL);
    FastarmArmDimensions dims;
    CHECK(fastarm_arm_estimator_dimensions(e, &dims) == FASTARM_STATUS_OK);
    CHECK(dims.joints == 3 && dims.states == 12 && dims.measurements == 15 && dims.inputs == 3 && dims.outputs == 21);
    CHECK(strcmp(fastarm_arm_estimator_measurement_name(e, 3), "q_m_waist") == 0);
    CHECK(strcmp(fastarm_arm_estimator_output_name(e, 11), "dddq_elbow") == 0);
    CHECK(fastarm_arm_estimator_output_name(e, 21) == NULL && fastarm_arm_estimator_measurement_name(NULL, 0) == NULL);
    /* At q = 0 (both links horizontal) the arm is held by its gravity torque g(0) (the links' moments
     * about the pitch axes), which stretches the springs by g / K. */
    const double gravity[3] = {0.0, -(1.5 * 0.15 + 1.0 * 0.425) * 9.81, -(1.0 * 0.125) * 9.81};
    const double stiffness[3] = {3000.0, 2000.0, 800.0};
    double z[15], mean[21], std[21];
    for (int i = 0; i < 15; ++i) z[i] = NAN;
    for (int i = 0; i < 3; ++i) {
        z[i] = 0.0;
        z[3 + i] = gravity[i] / stiffness[i];
    }
    double tau[3];
    for (int i = 0; i < 3; ++i) tau[i] = gravity[i];
    for (int k = 0; k < 200; ++k) CHECK(fastarm_arm_estimator_step(e, 0.001 * k, z, 15, tau, 3) == FASTARM_STATUS_OK);
    FastarmArmStepInfo info;
    CHECK(fastarm_arm_estimator_read(e, mean, std, 21, &info) == FASTARM_STATUS_OK);
    CHECK(fabs(info.time - 0.199) < 1e-12 && info.repairs == 0 && info.rows_used == 6);
    for (int i = 0; i < 21; ++i) CHECK(isfinite(mean[i]) && isfinite(std[i]));
    for (int i = 6; i < 12; ++i) CHECK(fabs(mean[i]) < 1e-3); /* acceleration and jerk at rest */
    CHECK(fastarm_arm_estimator_step(e, 0.2, z, 4, tau, 3) == FASTARM_STATUS_WRONG_SIZE);
    CHECK(fastarm_arm_estimator_read(e, mean, std, 20, &info) == FASTARM_STATUS_WRONG_SIZE);
    CHECK(fastarm_arm_estimator_step(e, 0.1, z, 15, tau, 3) == FASTARM_STATUS_INPUT_ERROR); /* time going back */
    CHECK(fastarm_arm_estimator_reset(e) == FASTARM_STATUS_OK);
    fastarm_arm_estimator_destroy(e);
    fastarm_arm_estimator_destroy(NULL);
}

int main(void) {
    the_registry_lists_the_names_a_config_takes();
    every_filter_runs_and_reset_repeats_it();
    bad_calls_return_codes_and_leave_the_estimator_unchanged();
    par2_loop_tracks_the_cycle_and_reset_repeats_it();
    par2_bad_calls_return_codes_and_leave_the_state_unchanged();
    fivebar_loop_tracks_the_sine_with_every_controller();
    fivebar_bad_calls_return_codes();
    the_arm_estimator_runs_from_a_urdf();
    printf("%d passed, %d failed\n", checks - failures, failures);
    return failures ? 1 : 0;
}
