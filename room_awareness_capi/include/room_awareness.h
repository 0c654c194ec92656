#ifndef ROOM_AWARENESS_H
#define ROOM_AWARENESS_H

/* Generated from room_awareness_capi/src/lib.rs by cbindgen (build.rs); do not edit. */

#include <stdarg.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>

/**
 * Bytes of the room awareness's part of a team message.
 */
#define RA_TEAM_PART_BYTES 32

/**
 * What a call did.
 */
typedef enum RaStatus {
  /**
   * Done.
   */
  RA_STATUS_OK = 0,
  /**
   * A pointer that must not be NULL was NULL.
   */
  RA_STATUS_NULL_ARGUMENT = 1,
  /**
   * The configuration is not valid TOML, has an unknown field or a value out
   * of range (the message names it).
   */
  RA_STATUS_INVALID_CONFIG = 2,
  /**
   * The frame is inconsistent: image size and buffer length, or a value that
   * is not finite.
   */
  RA_STATUS_INVALID_FRAME = 3,
  /**
   * A model file could not be read, written or used.
   */
  RA_STATUS_MODEL_ERROR = 4,
  /**
   * An internal error; the handle should be destroyed.
   */
  RA_STATUS_PANIC = 5,
  /**
   * A teammate's team-message part was refused: forged, stale, replayed,
   * malformed or this robot's own (the message says which).
   */
  RA_STATUS_PART_REFUSED = 6,
} RaStatus;

/**
 * The command for the self-localization after a frame.
 */
typedef enum RaCommand {
  /**
   * Nothing to do.
   */
  RA_COMMAND_NONE = 0,
  /**
   * Mirror every pose hypothesis: (x, y, θ) → (−x, −y, θ + π).
   */
  RA_COMMAND_FLIP_POSE = 1,
  /**
   * Drop the hypotheses in the mirrored cluster.
   */
  RA_COMMAND_PURGE_REFLECTION = 2,
  /**
   * Keep the positions, forget the orientation (after getting up).
   */
  RA_COMMAND_RESET_ORIENTATION = 3,
} RaCommand;

/**
 * One robot's room awareness (opaque to C).
 */
typedef struct RaHandle RaHandle;

/**
 * Checks teammates' parts (opaque to C).
 */
typedef struct RaPartOpener RaPartOpener;

/**
 * The room awareness's part of a team message (match mode), decoded.
 */
typedef struct RaTeamPart {
  /**
   * The sender, 1 to 20.
   */
  uint8_t player;
  bool fallen;
  bool penalised;
  /**
   * The sender flipped its pose since its last part.
   */
  bool flipped;
  /**
   * The sender's pose is in doubt (since a fall, a penalty, a reset or a
   * flip, until its room confirms it or the team finds a ball it saw since
   * then where its teammates see it): its ball calls no teammate mirrored.
   */
  bool in_doubt;
  /**
   * Its self-localization's pose, metres and radians (cm and 1/10000 rad on
   * the wire).
   */
  float pose_x_m;
  float pose_y_m;
  float pose_theta_rad;
  /**
   * Its confidence in the current and in the mirrored pose, 0 to 1.
   */
  float confidence_current;
  float confidence_mirrored;
  /**
   * Whether it sees a ball; where on the field (metres) and how old, ms.
   */
  bool has_ball;
  float ball_x_m;
  float ball_y_m;
  uint32_t ball_age_ms;
  /**
   * The identity of the venue model it started with (0: none).
   */
  uint32_t venue_model;
  /**
   * The sender's wall clock, ms modulo 2^32.
   */
  uint32_t sent_ms;
} RaTeamPart;

/**
 * One camera frame with what the robot's software knows at its capture. Field
 * coordinates per SPL convention (centre spot, +x to the opponent goal).
 */
typedef struct RaFrame {
  /**
   * Capture time, seconds, on any steadily increasing clock.
   */
  double time_s;
  /**
   * The top camera's image, YUYV 4:2:2: `width * height * 2` bytes.
   */
  const uint8_t *yuyv;
  size_t yuyv_len;
  uint32_t width;
  uint32_t height;
  /**
   * The self-localization's estimate, metres and radians.
   */
  double pose_x_m;
  double pose_y_m;
  double pose_theta_rad;
  /**
   * Head joint angles at capture, radians.
   */
  double head_yaw_rad;
  double head_pitch_rad;
  /**
   * Torso tilt from the inertial unit, radians.
   */
  double torso_roll_rad;
  double torso_pitch_rad;
  /**
   * Body rotation since the previous frame from odometry, radians.
   */
  double odometry_rotation_rad;
  /**
   * Position spread of the self-localization (standard deviation), metres.
   */
  double localization_spread_m;
  /**
   * Share of its hypotheses nearer the mirrored pose than the estimate.
   */
  double reflection_share;
  /**
   * Circular standard deviation of the estimate's headings, radians.
   */
  double heading_spread_rad;
  bool fallen;
  bool penalised;
  /**
   * The self-localization was set or reset since the last frame (not by a
   * command of this library).
   */
  bool localization_reset;
} RaFrame;

/**
 * What a frame gave.
 */
typedef struct RaResult {
  /**
   * Confidence in the current pose and in its mirror image, 0 to 1.
   */
  double confidence_current;
  double confidence_mirrored;
  /**
   * What the self-localization should do now.
   */
  enum RaCommand command;
  /**
   * Whether this frame was learned into the model.
   */
  bool trained;
  /**
   * Active gaze: whether the robot's behaviour is asked for a glance, and
   * where: head yaw and pitch (radians; yaw left positive, pitch down
   * positive) held for `look_at_hold_s` seconds, between its looks at the
   * ball. Zero when there is none.
   */
  bool has_look_at;
  double look_at_yaw;
  double look_at_pitch;
  double look_at_hold_s;
} RaResult;

#ifdef __cplusplus
extern "C" {
#endif // __cplusplus

/**
 * Writes this robot's part for team `team`, sealed with the team's 32-byte
 * `key` (`team_message_key.toml`), into `out` ([`RA_TEAM_PART_BYTES`] bytes);
 * the team's own message code puts it beside its own content.
 *
 * # Safety
 * `key` points to 32 readable bytes, `part` to a valid [`RaTeamPart`], `out`
 * to [`RA_TEAM_PART_BYTES`] writable bytes.
 */
enum RaStatus ra_team_part_seal(uint8_t team,
                                const uint8_t *key,
                                const struct RaTeamPart *part,
                                uint8_t *out);

/**
 * Makes an opener for the parts of team `team`'s messages, as robot
 * `own_player` receives them, with the team's 32-byte `key`; parts sent more
 * than `max_skew_ms` from the receiver's clock are refused as stale.
 *
 * # Safety
 * `key` points to 32 readable bytes; `out` to writable storage for a pointer.
 */
enum RaStatus ra_team_part_opener_create(uint8_t team,
                                         uint8_t own_player,
                                         const uint8_t *key,
                                         uint32_t max_skew_ms,
                                         struct RaPartOpener **out);

/**
 * Opens a teammate's part (`len` bytes at `bytes`) received when this robot's
 * wall clock read `now_ms` (modulo 2^32) into `*out`; [`RaStatus::PartRefused`]
 * with the reason in [`ra_last_error`] if it is forged, stale, replayed,
 * malformed or this robot's own.
 *
 * # Safety
 * `opener` is a live opener; `bytes` points to `len` readable bytes; `out` to
 * writable storage for an [`RaTeamPart`].
 */
enum RaStatus ra_team_part_open(struct RaPartOpener *opener,
                                const uint8_t *bytes,
                                size_t len,
                                uint32_t now_ms,
                                struct RaTeamPart *out);

/**
 * Destroys an opener; NULL is ignored.
 *
 * # Safety
 * `opener` is NULL or from [`ra_team_part_opener_create`], not destroyed
 * before, not used afterwards.
 */
void ra_team_part_opener_destroy(struct RaPartOpener *opener);

/**
 * Creates a room awareness from a TOML configuration and stores its handle in
 * `*out` (NULL on an error).
 *
 * # Safety
 * `config_toml` is NULL (the defaults) or a NUL-terminated string; `out` points
 * to writable storage for one pointer.
 */
enum RaStatus ra_create(const char *config_toml, struct RaHandle **out);

/**
 * Destroys a handle made by [`ra_create`]; NULL is ignored.
 *
 * # Safety
 * `handle` is NULL or a handle from [`ra_create`] not destroyed before; it is
 * not used afterwards.
 */
void ra_destroy(struct RaHandle *handle);

/**
 * Processes one frame and fills `*result`.
 *
 * # Safety
 * `handle` is a live handle from [`ra_create`]; `frame` points to a valid
 * [`RaFrame`] whose `yuyv` points to `yuyv_len` readable bytes; `result`
 * points to writable storage for an [`RaResult`].
 */
enum RaStatus ra_process(struct RaHandle *handle,
                         const struct RaFrame *frame,
                         struct RaResult *result);

/**
 * Loads a model file (a venue's, or the team's) as the handle's model.
 *
 * # Safety
 * `handle` is a live handle; `path` a NUL-terminated string.
 */
enum RaStatus ra_load_model(struct RaHandle *handle, const char *path);

/**
 * Saves the handle's model to a file (atomically).
 *
 * # Safety
 * `handle` is a live handle; `path` a NUL-terminated string.
 */
enum RaStatus ra_save_model(const struct RaHandle *handle, const char *path);

/**
 * The number of tiles the handle's model knows.
 *
 * # Safety
 * `handle` is NULL (0) or a live handle.
 */
size_t ra_known_tiles(const struct RaHandle *handle);

/**
 * The message of this thread's last error ("" if none yet), valid until the
 * next call of this library on the same thread.
 */
const char *ra_last_error(void);

#ifdef __cplusplus
}  // extern "C"
#endif  // __cplusplus

#endif  /* ROOM_AWARENESS_H */
