/*
 * The room awareness from C (or C++), as a robot framework would call it.
 *
 * It learns one camera frame at a pose, then the self-localization is set to
 * the mirrored pose and the same view comes again: the room awareness answers
 * with a flip. It also shows the errors: a configuration with a typo, a frame
 * whose buffer is too short.
 *
 * Usage: example MODEL_FILE [FRAME.yuv422 WIDTH HEIGHT]
 *   without a frame file it makes a synthetic 640x480 frame.
 *
 * Build (from the workspace root, after cargo build -p room_awareness_capi):
 *   cc -std=c11 -I room_awareness_capi/include room_awareness_capi/examples/c/example.c \
 *      target/debug/libroom_awareness_capi.a -lpthread -ldl -lm -o example
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "room_awareness.h"

static int failed(RaStatus status, const char *what) {
    if (status != RA_STATUS_OK) {
        fprintf(stderr, "%s: status %d: %s\n", what, (int)status, ra_last_error());
        return 1;
    }
    return 0;
}

/* Vertical bands of colour and brightness, different across the image. */
static uint8_t *synthetic_frame(uint32_t width, uint32_t height) {
    uint8_t *yuyv = (uint8_t *)malloc((size_t)width * height * 2);
    if (yuyv == NULL) {
        return NULL;
    }
    for (uint32_t v = 0; v < height; v++) {
        for (uint32_t u = 0; u < width; u += 2) {
            uint8_t *p = yuyv + ((size_t)v * width + u) * 2;
            uint32_t band = u * 8 / width;
            uint8_t y = (uint8_t)(40 + 25 * band);
            p[0] = y;
            p[1] = (uint8_t)(band % 2 ? 60 : 190);  /* U */
            p[2] = y;
            p[3] = (uint8_t)(band % 3 ? 200 : 70);  /* V */
        }
    }
    return yuyv;
}

static uint8_t *read_frame(const char *path, size_t expected) {
    FILE *file = fopen(path, "rb");
    if (file == NULL) {
        perror(path);
        return NULL;
    }
    uint8_t *yuyv = (uint8_t *)malloc(expected);
    size_t got = yuyv ? fread(yuyv, 1, expected, file) : 0;
    fclose(file);
    if (got != expected) {
        fprintf(stderr, "%s: %zu bytes, expected %zu\n", path, got, expected);
        free(yuyv);
        return NULL;
    }
    return yuyv;
}

int main(int argc, char **argv) {
    if (argc != 2 && argc != 5) {
        fprintf(stderr, "usage: %s MODEL_FILE [FRAME.yuv422 WIDTH HEIGHT]\n", argv[0]);
        return 64;
    }
    uint32_t width = 640, height = 480;
    uint8_t *yuyv;
    if (argc == 5) {
        width = (uint32_t)strtoul(argv[3], NULL, 10);
        height = (uint32_t)strtoul(argv[4], NULL, 10);
        yuyv = read_frame(argv[2], (size_t)width * height * 2);
    } else {
        yuyv = synthetic_frame(width, height);
    }
    if (yuyv == NULL) {
        return 1;
    }

    /* A typo in the configuration is refused, and the message names it. */
    RaHandle *bad = NULL;
    RaStatus status = ra_create("[filter]\nparticels = 3\n", &bad);
    printf("bad config: status %d, handle %s, message: %s\n", (int)status, bad ? "set" : "NULL",
           ra_last_error());

    RaHandle *ra = NULL;
    if (failed(ra_create("", &ra), "ra_create")) {
        return 1;
    }

    /* Learning: the robot stands at its pose, head still, well localised. */
    RaFrame frame;
    memset(&frame, 0, sizeof frame);
    frame.yuyv = yuyv;
    frame.yuyv_len = (size_t)width * height * 2;
    frame.width = width;
    frame.height = height;
    frame.pose_x_m = -2.0;
    frame.pose_y_m = -1.5;
    frame.pose_theta_rad = 0.5;
    frame.head_pitch_rad = 0.1;
    frame.localization_spread_m = 0.1;
    frame.heading_spread_rad = 0.05;
    frame.localization_reset = true;
    RaResult result;
    int trained = 0;
    for (int i = 0; i < 30; i++) {
        frame.time_s = i / 30.0;
        if (failed(ra_process(ra, &frame, &result), "ra_process")) {
            return 1;
        }
        frame.localization_reset = false;
        trained += result.trained ? 1 : 0;
    }
    printf("learned %d of 30 frames, %zu tiles known\n", trained, ra_known_tiles(ra));

    /* The self-localization is set to the mirrored pose; the view is the same. */
    frame.pose_x_m = 2.0;
    frame.pose_y_m = 1.5;
    frame.pose_theta_rad = 0.5 + 3.14159265358979323846;
    frame.localization_reset = true;
    int flipped_after = -1;
    for (int i = 0; i < 300 && flipped_after < 0; i++) {
        frame.time_s = 1.0 + i / 30.0;
        if (failed(ra_process(ra, &frame, &result), "ra_process")) {
            return 1;
        }
        frame.localization_reset = false;
        if (result.command == RA_COMMAND_FLIP_POSE) {
            flipped_after = i + 1;
        }
    }
    printf("mirrored: confidence current %.3f, mirrored %.3f; flip after %d frames\n",
           result.confidence_current, result.confidence_mirrored, flipped_after);

    /* A frame whose buffer does not match its size is refused. */
    RaFrame short_frame = frame;
    short_frame.yuyv_len = 10;
    status = ra_process(ra, &short_frame, &result);
    printf("short buffer: status %d, message: %s\n", (int)status, ra_last_error());

    /* The model, saved and loaded into a new handle. */
    RaHandle *again = NULL;
    if (failed(ra_save_model(ra, argv[1]), "ra_save_model") || failed(ra_create(NULL, &again), "ra_create") ||
        failed(ra_load_model(again, argv[1]), "ra_load_model")) {
        return 1;
    }
    printf("model saved and loaded: %zu tiles\n", ra_known_tiles(again));

    /* Match mode: this robot's part of a team message, sealed with the team's
       key, opened by a teammate; one changed byte and it is refused. */
    uint8_t key[32];
    for (int i = 0; i < 32; i++) {
        key[i] = (uint8_t)(i * 7 + 1);
    }
    RaTeamPart mine;
    memset(&mine, 0, sizeof mine);
    mine.player = 2;
    mine.pose_x_m = -2.5f;
    mine.pose_y_m = 1.25f;
    mine.pose_theta_rad = 3.0f;
    mine.confidence_current = 0.9f;
    mine.confidence_mirrored = 0.05f;
    mine.in_doubt = true;
    mine.has_ball = true;
    mine.ball_x_m = 1.5f;
    mine.ball_y_m = -0.5f;
    mine.ball_age_ms = 300;
    mine.sent_ms = 123456;
    uint8_t wire[RA_TEAM_PART_BYTES];
    RaPartOpener *opener = NULL;
    RaTeamPart got;
    memset(&got, 0, sizeof got);
    if (failed(ra_team_part_seal(5, key, &mine, wire), "ra_team_part_seal") ||
        failed(ra_team_part_opener_create(5, 4, key, 2000, &opener), "ra_team_part_opener_create") ||
        failed(ra_team_part_open(opener, wire, sizeof wire, 123500, &got), "ra_team_part_open")) {
        return 1;
    }
    printf("team part: %d bytes, player %d at (%.2f, %.2f), ball (%.2f, %.2f), confidence %.2f, in doubt %d\n",
           (int)sizeof wire, (int)got.player, got.pose_x_m, got.pose_y_m, got.ball_x_m, got.ball_y_m,
           got.confidence_current, (int)got.in_doubt);
    wire[3] ^= 1;
    status = ra_team_part_open(opener, wire, sizeof wire, 123600, &got);
    printf("changed part: status %d, message: %s\n", (int)status, ra_last_error());
    ra_team_part_opener_destroy(opener);

    ra_destroy(again);
    ra_destroy(ra);
    free(yuyv);
    return flipped_after > 0 ? 0 : 2;
}
