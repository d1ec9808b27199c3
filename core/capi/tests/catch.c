/*
 * A whole catch through the C ABI, and its refusals. Built with the system C compiler by
 * core/capi/tests/c_abi.rs, which records a closed-loop catch on the fixture in Rust first.
 *
 *     catch_test MODEL.json RECORDING.bin
 *
 * RECORDING.bin: the recording header below, the SoftcatchConfig the Rust run used, then per
 * tick the SoftcatchInput it stepped, the SoftcatchOutput it got and its status (int32_t).
 * The catcher here is made from this program's own configuration (softcatch_config_default
 * and the fields the Rust run changed) and the model file's bytes, and replays every input;
 * each output must equal the Rust run's bit for bit: the same code on the same inputs.
 * Then each bad input must give its status. Exit 0 when everything held.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "softcatch.h"

#define MAGIC 0x53434331u /* "SCC1" */

typedef struct {
    uint32_t magic;
    uint32_t abi_version;
    uint32_t ticks;
    uint32_t reserved;
} RecordingHeader;

static int failures = 0;

#define CHECK(cond, ...)                                                    \
    do {                                                                    \
        if (!(cond)) {                                                      \
            fprintf(stderr, "FAILED %s:%d: ", __FILE__, __LINE__);          \
            fprintf(stderr, __VA_ARGS__);                                   \
            fprintf(stderr, "\n");                                          \
            failures++;                                                     \
        }                                                                   \
    } while (0)

static unsigned char *read_file(const char *path, size_t *len) {
    FILE *f = fopen(path, "rb");
    if (!f) {
        fprintf(stderr, "cannot open %s\n", path);
        exit(2);
    }
    fseek(f, 0, SEEK_END);
    long n = ftell(f);
    fseek(f, 0, SEEK_SET);
    unsigned char *bytes = malloc((size_t)n + 1);
    if (!bytes || fread(bytes, 1, (size_t)n, f) != (size_t)n) {
        fprintf(stderr, "cannot read %s\n", path);
        exit(2);
    }
    fclose(f);
    *len = (size_t)n;
    return bytes;
}

static SoftcatchCatcher *make(const SoftcatchConfig *config, const unsigned char *model,
                              size_t model_len) {
    SoftcatchCatcher *c = NULL;
    char error[256];
    int status = softcatch_catcher_new(config, model, model_len, &c, error, sizeof error);
    if (status != SOFTCATCH_OK) {
        fprintf(stderr, "softcatch_catcher_new: %d: %s\n", status, error);
        exit(1);
    }
    return c;
}

/* A fresh catcher stepped on the first recorded tick with one field spoiled. */
static void expect_fault(const SoftcatchConfig *config, const unsigned char *model,
                         size_t model_len, SoftcatchInput input, const char *name,
                         const char *field) {
    SoftcatchCatcher *c = make(config, model, model_len);
    SoftcatchOutput out = {.version = SOFTCATCH_ABI_VERSION};
    int status = softcatch_step(c, &input, &out);
    char message[256];
    CHECK(softcatch_fault_message(c, message, sizeof message) == SOFTCATCH_OK,
          "%s: fault message", name);
    CHECK(status == SOFTCATCH_FAULT, "%s: status %d, expected SOFTCATCH_FAULT", name, status);
    CHECK(out.phase == 4, "%s: phase %u, expected 4 (Fault)", name, out.phase);
    CHECK(strstr(message, field) != NULL, "%s: message \"%s\" does not name %s", name, message,
          field);
    for (int j = 0; j < 7; j++) {
        CHECK(isfinite(out.tau_d[j]), "%s: tau_d[%d] is not finite", name, j);
    }
    printf("%s: SOFTCATCH_FAULT, \"%s\"\n", name, message);
    softcatch_catcher_free(c);
}

/* softcatch_catcher_new refuses `config` with SOFTCATCH_ERR_CONFIG, leaves no catcher and
 * names `field` in its message. */
static void expect_refused(const SoftcatchConfig *config, const unsigned char *model,
                           size_t model_len, const char *name, const char *field) {
    SoftcatchCatcher *none = (SoftcatchCatcher *)1;
    char error[256] = "";
    int status = softcatch_catcher_new(config, model, model_len, &none, error, sizeof error);
    CHECK(status == SOFTCATCH_ERR_CONFIG && none == NULL,
          "%s: status %d, expected SOFTCATCH_ERR_CONFIG and no catcher", name, status);
    CHECK(strstr(error, field) != NULL, "%s: message \"%s\" does not name %s", name, error,
          field);
    printf("%s: SOFTCATCH_ERR_CONFIG, \"%s\"\n", name, error);
}

int main(int argc, char **argv) {
    if (argc != 3) {
        fprintf(stderr, "usage: %s MODEL.json RECORDING.bin\n", argv[0]);
        return 2;
    }
    size_t model_len, rec_len;
    unsigned char *model = read_file(argv[1], &model_len);
    unsigned char *rec = read_file(argv[2], &rec_len);
    RecordingHeader header;
    memcpy(&header, rec, sizeof header);
    size_t tick_size = sizeof(SoftcatchInput) + sizeof(SoftcatchOutput) + sizeof(int32_t);
    if (header.magic != MAGIC || header.abi_version != SOFTCATCH_ABI_VERSION ||
        rec_len != sizeof header + sizeof(SoftcatchConfig) + header.ticks * tick_size) {
        fprintf(stderr, "%s: not a recording of this ABI (%zu bytes)\n", argv[2], rec_len);
        return 2;
    }
    SoftcatchConfig recorded;
    memcpy(&recorded, rec + sizeof header, sizeof recorded);

    /* This program's own configuration: the defaults, then what the rig differs in. */
    SoftcatchConfig config;
    CHECK(softcatch_config_default(recorded.robot, &config) == SOFTCATCH_OK, "defaults");
    config.method = recorded.method;
    config.object_mass = recorded.object_mass;
    config.object_radius = recorded.object_radius;
    config.object_restitution = recorded.object_restitution;
    config.has_contact_law = recorded.has_contact_law;
    config.contact_stiffness = recorded.contact_stiffness;
    config.contact_exponent = recorded.contact_exponent;
    config.plate_mass = recorded.plate_mass;
    memcpy(config.plate_com, recorded.plate_com, sizeof config.plate_com);
    memcpy(config.sensor_offset, recorded.sensor_offset, sizeof config.sensor_offset);
    config.planner_dt = recorded.planner_dt;
    config.planner_work_budget = recorded.planner_work_budget;
    CHECK(memcmp(&config, &recorded, sizeof config) == 0,
          "the configuration built here differs from the Rust run's");

    /* 1. The whole catch, bit for bit. */
    SoftcatchCatcher *c = make(&config, config.method == SOFTCATCH_METHOD_FP_IC ? NULL : model,
                               config.method == SOFTCATCH_METHOD_FP_IC ? 0 : model_len);
    const unsigned char *p = rec + sizeof header + sizeof(SoftcatchConfig);
    uint32_t phases_seen = 0, mismatches = 0;
    double worst = 0.0;
    SoftcatchInput first;
    memcpy(&first, p, sizeof first);
    for (uint32_t k = 0; k < header.ticks; k++, p += tick_size) {
        SoftcatchInput in;
        SoftcatchOutput expected, out = {.version = SOFTCATCH_ABI_VERSION};
        int32_t expected_status;
        memcpy(&in, p, sizeof in);
        memcpy(&expected, p + sizeof in, sizeof expected);
        memcpy(&expected_status, p + sizeof in + sizeof expected, sizeof expected_status);
        int status = softcatch_step(c, &in, &out);
        phases_seen |= 1u << out.phase;
        if (status != expected_status || out.phase != expected.phase ||
            memcmp(out.tau_d, expected.tau_d, sizeof out.tau_d) != 0) {
            if (mismatches++ < 5) {
                fprintf(stderr, "tick %u: status %d/%d phase %u/%u tau_d[1] %.17g/%.17g\n", k,
                        status, expected_status, out.phase, expected.phase, out.tau_d[1],
                        expected.tau_d[1]);
            }
        }
        for (int j = 0; j < 7; j++) {
            double d = fabs(out.tau_d[j] - expected.tau_d[j]);
            worst = d > worst ? d : worst;
        }
    }
    CHECK(mismatches == 0, "%u of %u ticks differ from the Rust run (largest |dtau| %.3g Nm)",
          mismatches, header.ticks, worst);
    printf("catch: %u ticks, phases seen 0x%x, %u mismatches, largest |dtau| %.3g Nm\n",
           header.ticks, phases_seen, mismatches, worst);
    softcatch_catcher_free(c);

    /* 2. Bad inputs, each with its status. */
    SoftcatchInput bad = first;
    bad.robot.q[2] = NAN;
    expect_fault(&config, model, model_len, bad, "NaN joint position", "robot_state.q");
    bad = first;
    bad.wrench.time = first.robot.time - 1.0;
    expect_fault(&config, model, model_len, bad, "stale wrench", "wrench.time");
    bad = first;
    bad.robot.O_T_EE[0] = 2.0; /* not a rotation */
    expect_fault(&config, model, model_len, bad, "non-rigid O_T_EE", "O_T_EE");

    c = make(&config, model, model_len);
    SoftcatchOutput out = {.version = SOFTCATCH_ABI_VERSION};
    CHECK(softcatch_step(NULL, &first, &out) == SOFTCATCH_ERR_NULL, "null catcher");
    CHECK(softcatch_step(c, NULL, &out) == SOFTCATCH_ERR_NULL, "null input");
    CHECK(softcatch_step(c, &first, NULL) == SOFTCATCH_ERR_NULL, "null output");
    CHECK(softcatch_fault_message(NULL, NULL, 0) == SOFTCATCH_ERR_NULL, "null message");
    bad = first;
    bad.version = SOFTCATCH_ABI_VERSION + 1;
    CHECK(softcatch_step(c, &bad, &out) == SOFTCATCH_ERR_VERSION, "input version");
    out.version = 0;
    CHECK(softcatch_step(c, &first, &out) == SOFTCATCH_ERR_VERSION, "output version");
    out.version = SOFTCATCH_ABI_VERSION;
    CHECK(softcatch_step(c, &first, &out) == SOFTCATCH_OK,
          "a refused call leaves the catcher untouched");
    softcatch_catcher_free(c);
    softcatch_catcher_free(NULL);
    printf("null pointers: SOFTCATCH_ERR_NULL; wrong versions: SOFTCATCH_ERR_VERSION\n");

    /* 3. Refused configurations and models name what is wrong. */
    SoftcatchCatcher *none = (SoftcatchCatcher *)1;
    char error[256];
    SoftcatchConfig k = config;
    k.version = 7;
    CHECK(softcatch_catcher_new(&k, model, model_len, &none, error, sizeof error) ==
              SOFTCATCH_ERR_VERSION && none == NULL,
          "config version");
    k = config;
    k.object_mass = -1.0;
    expect_refused(&k, model, model_len, "negative object mass", "mass");
    k = config;
    k.has_expected_release = 1;
    k.expected_release[0] = 0.45;
    k.expected_release[1] = NAN;
    k.expected_release[2] = 0.8;
    expect_refused(&k, model, model_len, "NaN release point", "expected_release");
    k = config;
    k.reserved = 1;
    expect_refused(&k, model, model_len, "reserved not zero", "reserved");
    k = config;
    k.warm_up = 2;
    expect_refused(&k, model, model_len, "warm_up neither 0 nor 1", "warm_up");
    k = config;
    k.planner_dt = 0.0025;
    expect_refused(&k, model, model_len, "planner step of 2.5 ticks", "planner.dt");
    k = config;
    k.planner_work_budget = 3;
    expect_refused(&k, model, model_len, "work budget below 4", "work_budget");
    k = config;
    k.method = 9;
    expect_refused(&k, model, model_len, "unknown method", "method");
    k = config;
    k.method = SOFTCATCH_METHOD_VM_VIC;
    expect_refused(&k, NULL, 0, "VM-VIC without a model", "model");
    const char *not_a_model = "{\"format\": \"something else\", \"version\": 1}";
    CHECK(softcatch_catcher_new(&config, (const unsigned char *)not_a_model,
                                strlen(not_a_model), &none, error, sizeof error) ==
              SOFTCATCH_ERR_MODEL && strstr(error, "format") != NULL,
          "not a model: \"%s\"", error);
    printf("not a model file: SOFTCATCH_ERR_MODEL, \"%s\"\n", error);
    CHECK(softcatch_catcher_new(NULL, model, model_len, &none, error, sizeof error) ==
              SOFTCATCH_ERR_NULL,
          "null config");
    CHECK(softcatch_config_default(9, &config) == SOFTCATCH_ERR_CONFIG, "unknown robot");
    CHECK(softcatch_struct_size(SOFTCATCH_STRUCT_CONFIG) == sizeof(SoftcatchConfig) &&
              softcatch_struct_size(SOFTCATCH_STRUCT_INPUT) == sizeof(SoftcatchInput) &&
              softcatch_struct_size(SOFTCATCH_STRUCT_OUTPUT) == sizeof(SoftcatchOutput) &&
              softcatch_struct_size(99) == 0,
          "the header's struct sizes are the library's");

    free(model);
    free(rec);
    if (failures) {
        fprintf(stderr, "%d checks failed\n", failures);
        return 1;
    }
    printf("all checks passed\n");
    return 0;
}
