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

static void every_filter_runs_and_reset_repeats_it(void) {
    for (int filter = 0; filter < 3; ++filter) {
        for (int formulation = 0; formulation < 2; ++formulation) {
            FastarmFiveBarEstimatorConfig config;
            CHECK(fastarm_fivebar_estimator_default_config(&config) == FASTARM_STATUS_OK);
            config.filter = filter;
            config.formulation = formulation;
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
    bad.filter = 7;
    CHECK(fastarm_fivebar_estimator_create(&bad, &e) == FASTARM_STATUS_INPUT_ERROR);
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

int main(void) {
    every_filter_runs_and_reset_repeats_it();
    bad_calls_return_codes_and_leave_the_estimator_unchanged();
    printf("%d passed, %d failed\n", checks - failures, failures);
    return failures ? 1 : 0;
}
