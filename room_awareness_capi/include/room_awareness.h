#ifndef ROOM_AWARENESS_H
#define ROOM_AWARENESS_H

/* Generated from room_awareness_capi/src/lib.rs by cbindgen (build.rs); do not edit. */

#include <stdarg.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>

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
} RaResult;

#ifdef __cplusplus
extern "C" {
#endif // __cplusplus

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
