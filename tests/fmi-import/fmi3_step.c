/* An independent FMI 3.0 co-simulation master for the tvc-hil FMUs (docs/fmu.md), on the
 * Modelica Reference-FMUs' own import layer (reference-fmus/: FMI.c, FMI3.c and the standard
 * headers, BSD-2-Clause, from github.com/modelica/Reference-FMUs at 1258711a): it loads the
 * FMU's binary, sets the configuration, runs a pitch step command at a fixed communication
 * step and prints the outputs as CSV. Built and run by tests/host/test_fmu.py:
 *
 *   cc -std=gnu11 -Ireference-fmus fmi3_step.c reference-fmus/FMI.c reference-fmus/FMI3.c -ldl -lm
 *   fmi3_step LIB TOKEN CONFIG_VR CONFIG PITCH_VR STOP_S H_S STEP_T_S PITCH_DEG OUT_VR...
 *
 * The pitch command is PITCH_DEG from the first communication point at or after
 * STEP_T_S - H_S/2, else 0. Exit status 0 on success, 1 on an FMI error (logged on stderr). */
#include <stdio.h>
#include <stdlib.h>

#include "FMI3.h"

static void log_message(FMIInstance *instance, FMIStatus status, const char *category, const char *message) {
    (void)instance;
    fprintf(stderr, "[%d] %s: %s\n", (int)status, category, message);
}

#define CALL(f) do { if ((f) > FMIWarning) { status = 1; goto END; } } while (0)

int main(int argc, char *argv[]) {
    if (argc < 11) {
        fprintf(stderr, "usage: %s LIB TOKEN CONFIG_VR CONFIG PITCH_VR STOP_S H_S STEP_T_S PITCH_DEG OUT_VR...\n", argv[0]);
        return 2;
    }
    const char *lib = argv[1], *token = argv[2], *config = argv[4];
    const fmi3ValueReference config_vr = (fmi3ValueReference)strtoul(argv[3], NULL, 10);
    const fmi3ValueReference pitch_vr = (fmi3ValueReference)strtoul(argv[5], NULL, 10);
    const double stop = atof(argv[6]), h = atof(argv[7]), step_t = atof(argv[8]), pitch = atof(argv[9]);
    const size_t n_out = (size_t)(argc - 10);
    fmi3ValueReference *out_vr = calloc(n_out, sizeof *out_vr);
    fmi3Float64 *values = calloc(n_out, sizeof *values);
    for (size_t i = 0; i < n_out; i++) out_vr[i] = (fmi3ValueReference)strtoul(argv[10 + i], NULL, 10);
    int status = 0;

    FMIInstance *S = FMICreateInstance("fmi3_step", log_message, NULL);
    if (!S || FMILoadPlatformBinary(S, lib) != FMIOK) {
        fprintf(stderr, "cannot load %s\n", lib);
        return 1;
    }
    CALL(FMI3InstantiateCoSimulation(S, token, NULL, fmi3False, fmi3False, fmi3False, fmi3False, NULL, 0, NULL));
    CALL(FMI3SetString(S, &config_vr, 1, &config, 1));
    CALL(FMI3EnterInitializationMode(S, fmi3False, 0.0, 0.0, fmi3True, stop));
    CALL(FMI3ExitInitializationMode(S));
    fmi3Boolean event, terminate, early;
    fmi3Float64 last;
    const unsigned long steps = (unsigned long)(stop / h + 0.5);
    for (unsigned long k = 0; k < steps; k++) {
        const double t = k * h;
        const fmi3Float64 cmd = t >= step_t - h / 2 ? pitch : 0.0;
        CALL(FMI3SetFloat64(S, &pitch_vr, 1, &cmd, 1));
        CALL(FMI3DoStep(S, t, h, fmi3True, &event, &terminate, &early, &last));
        CALL(FMI3GetFloat64(S, out_vr, n_out, values, n_out));
        printf("%.17g", (k + 1) * h);
        for (size_t i = 0; i < n_out; i++) printf(",%.17g", values[i]);
        printf("\n");
    }
    CALL(FMI3Terminate(S));
END:
    if (S->component) FMI3FreeInstance(S);
    FMIFreeInstance(S);
    free(out_vr);
    free(values);
    return status;
}
