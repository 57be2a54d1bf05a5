/* The C API of Inbetween (libinbetween.so), for engines that take third-party code through a C
 * ABI: Unity's P/Invoke, Unreal's third-party libraries, Godot's GDExtension, any language's FFI.
 *
 * Two ways to use it:
 * - Local sampling: open an animation file (glTF 2.0, .gltf or .glb), list its clips, read a clip's
 *   skeleton, create instances and sample many instances at their own times in one call (the SIMD
 *   batch evaluator underneath) into the caller's array of transforms.
 * - Remote poses: connect to a pose server (`inbetween serve`), list its clips, subscribe, and poll
 *   the latest frame of each subscription without blocking, from the engine's own thread.
 *
 * Conventions, for every function:
 * - Every function returns an inbetween_status: INBETWEEN_OK (0) or an error code. After an
 *   error, inbetween_last_error() has a message naming what was wrong, for the calling thread.
 *   No C++ exception ever crosses this boundary.
 * - Handles are opaque pointers the library allocates in the open, create and connect
 *   functions and frees in the matching close, destroy or disconnect (which accept NULL).
 *   Outputs are written only on INBETWEEN_OK (but for the strings cut short, below).
 * - Every output buffer belongs to the caller, with its capacity passed beside it. Strings are
 *   copied snprintf-style: at most capacity - 1 bytes and a terminating NUL are written, the full
 *   length (without the NUL) goes to *length when length is not NULL, and a string that did not
 *   fit returns INBETWEEN_ERROR_BUFFER_TOO_SMALL (capacity 0 with a NULL buffer asks the length).
 * - Times are seconds (double); transforms are single-precision floats, rotations unit
 *   quaternions in x, y, z, w order (glTF's), translations in the file's scene units.
 * - Threads: a handle is used by one thread at a time (the caller's); different handles may be
 *   used from different threads. A library handle is read-only after it is opened, so instances
 *   of it may be sampled on several threads at once, each instance by one thread.
 *
 * Versions: INBETWEEN_ABI_VERSION is this header's; inbetween_abi_version() is the loaded
 * library's. They differ only when the binary interface changed (a function's signature or a
 * struct's layout): check the two are equal before anything else.
 */
#ifndef INBETWEEN_INBETWEEN_H
#define INBETWEEN_INBETWEEN_H

#include <stddef.h>
#include <stdint.h>

#if defined(_WIN32)
#if defined(INBETWEEN_C_BUILDING)
#define INBETWEEN_API __declspec(dllexport)
#else
#define INBETWEEN_API __declspec(dllimport)
#endif
#else
#define INBETWEEN_API __attribute__((visibility("default")))
#endif

#ifdef __cplusplus
extern "C" {
#endif

/* The binary interface this header describes; bumped whenever a signature or layout changes. */
#define INBETWEEN_ABI_VERSION 1

typedef enum inbetween_status {
  INBETWEEN_OK = 0,
  INBETWEEN_ERROR_INVALID_ARGUMENT = 1, /* a NULL handle, an index out of range, a bad value */
  INBETWEEN_ERROR_BUFFER_TOO_SMALL = 2, /* an output buffer's capacity is too small */
  INBETWEEN_ERROR_NOT_FOUND = 3,        /* no clip, joint or subscription by that name or id */
  INBETWEEN_ERROR_FILE = 4,             /* a file could not be read or is not a valid asset */
  INBETWEEN_ERROR_CONNECTION = 5,       /* could not connect, or the connection was lost */
  INBETWEEN_ERROR_SERVER = 6,           /* the server refused a request (message says why) */
  INBETWEEN_ERROR_TIMEOUT = 7,          /* no answer in time */
  INBETWEEN_ERROR_INTERNAL = 8          /* a bug or out of memory: please report the message */
} inbetween_status;

typedef enum inbetween_loop_mode {
  INBETWEEN_LOOP_CLAMP = 0,   /* hold the first/last pose outside the clip */
  INBETWEEN_LOOP_LOOP = 1,    /* wrap around */
  INBETWEEN_LOOP_PINGPONG = 2 /* forward, backward, forward, … */
} inbetween_loop_mode;

/* One joint's local transform: T · R · S, relative to its parent (40 bytes, no padding). */
typedef struct inbetween_transform {
  float translation[3];
  float rotation[4]; /* x, y, z, w */
  float scale[3];
} inbetween_transform;

/* The library's version, "0.1.0". The string is static; never free it. */
INBETWEEN_API const char* inbetween_version(void);
/* The loaded library's INBETWEEN_ABI_VERSION. */
INBETWEEN_API int inbetween_abi_version(void);
/* The message of the calling thread's last error ("" when none), valid until that thread's next
 * call into the library. The name of a status: inbetween_status_name(INBETWEEN_ERROR_FILE) is
 * "INBETWEEN_ERROR_FILE". */
INBETWEEN_API const char* inbetween_last_error(void);
INBETWEEN_API const char* inbetween_status_name(inbetween_status status);

/* ---------------------------------------------------------------------------------------------
 * Local sampling
 *
 * A library is one animation file: one skeleton (its joints, parents and rest pose) shared by
 * its clips. Opening it loads the file and compiles every clip for the batch evaluator (the cost
 * is there: allocation and work proportional to the file; nothing is loaded later). An instance
 * is one character playing one clip: a small allocation for its key cursors, made once in
 * inbetween_instance_create. inbetween_sample allocates nothing, takes no lock and starts no
 * thread: it runs the batch evaluator on the calling thread.
 * ------------------------------------------------------------------------------------------- */

typedef struct inbetween_library inbetween_library;
typedef struct inbetween_instance inbetween_instance;

INBETWEEN_API inbetween_status inbetween_library_open(const char* path, inbetween_library** out);
INBETWEEN_API void inbetween_library_close(inbetween_library* library);

/* The asset's name (the file's stem, "Fox" for Fox.glb). */
INBETWEEN_API inbetween_status inbetween_library_name(const inbetween_library* library,
                                                      char* buffer, size_t capacity,
                                                      size_t* length);
INBETWEEN_API inbetween_status inbetween_library_clip_count(const inbetween_library* library,
                                                            uint32_t* count);
/* A clip by name first, then by decimal index ("0", "1", …), as `inbetween sample --animation`
 * finds it. INBETWEEN_ERROR_NOT_FOUND lists the clips there are. */
INBETWEEN_API inbetween_status inbetween_library_find_clip(const inbetween_library* library,
                                                           const char* name_or_index,
                                                           uint32_t* clip);

typedef struct inbetween_clip_info {
  double start_time_s; /* the time line is [start_time_s, start_time_s + duration_s] */
  double duration_s;
  uint32_t joint_count;   /* the skeleton's joints: transforms per sampled instance */
  uint32_t float_count;   /* morph weights and float properties per sampled instance */
  uint32_t channel_count; /* animated channels (see inbetween_clip_channel) */
} inbetween_clip_info;

INBETWEEN_API inbetween_status inbetween_clip_name(const inbetween_library* library, uint32_t clip,
                                                   char* buffer, size_t capacity, size_t* length);
INBETWEEN_API inbetween_status inbetween_clip_get_info(const inbetween_library* library,
                                                       uint32_t clip, inbetween_clip_info* info);

/* The skeleton every clip of the library animates. parents[j] is j's parent joint, or -1 for a
 * root; a parent always comes before its children. rest is each joint's rest transform. Either
 * array may be NULL; capacity (in joints) must be at least the joint count. */
INBETWEEN_API inbetween_status inbetween_library_joint_count(const inbetween_library* library,
                                                             uint32_t* count);
INBETWEEN_API inbetween_status inbetween_library_joint_name(const inbetween_library* library,
                                                            uint32_t joint, char* buffer,
                                                            size_t capacity, size_t* length);
INBETWEEN_API inbetween_status inbetween_library_skeleton(const inbetween_library* library,
                                                          int32_t* parents,
                                                          inbetween_transform* rest,
                                                          size_t capacity);

typedef enum inbetween_channel_path {
  INBETWEEN_PATH_TRANSLATION = 0, /* 3 values */
  INBETWEEN_PATH_ROTATION = 1,    /* 4 values, x, y, z, w */
  INBETWEEN_PATH_SCALE = 2,       /* 3 values */
  INBETWEEN_PATH_WEIGHTS = 3,     /* one value per morph target */
  INBETWEEN_PATH_PROPERTY = 4     /* 1 value */
} inbetween_channel_path;

/* One animated channel of a clip, in the file's channel order. */
typedef struct inbetween_channel {
  uint32_t joint; /* the joint it animates (the glTF node, for a glTF file) */
  inbetween_channel_path path;
  uint32_t components;  /* values per sample */
  int32_t float_offset; /* weights and properties: where they start in a sample's floats */
} inbetween_channel;

INBETWEEN_API inbetween_status inbetween_clip_channel(const inbetween_library* library,
                                                      uint32_t clip, uint32_t channel,
                                                      inbetween_channel* out);
/* The "translation", "rotation", "scale", "weights" or "property" of a path (static string). */
INBETWEEN_API const char* inbetween_channel_path_name(inbetween_channel_path path);

/* Every channel of a clip at one time with the scalar reference evaluator (exact, unhurried; the
 * values `inbetween sample` prints): each channel's components one after another, in channel
 * order, into values (capacity floats; the sum of the channels' components are written). time_s
 * is any finite time on the clip's time line, mapped by loop. For tools and tests: engines
 * sample instances. */
INBETWEEN_API inbetween_status inbetween_clip_sample_channels(const inbetween_library* library,
                                                              uint32_t clip, double time_s,
                                                              inbetween_loop_mode loop,
                                                              float* values, size_t capacity);

/* An instance of one clip of library, which must outlive it. */
INBETWEEN_API inbetween_status inbetween_instance_create(const inbetween_library* library,
                                                         uint32_t clip, inbetween_loop_mode loop,
                                                         inbetween_instance** out);
INBETWEEN_API void inbetween_instance_destroy(inbetween_instance* instance);

/* Samples count instances, instance k at times_s[k] (seconds on its clip's time line, mapped by
 * its loop mode), in one batch pass on the calling thread. Instance k's joint transforms go to
 * transforms[k * stride …], its clip's joint_count of them (every joint: animated ones sampled,
 * the others at rest), and when floats is not NULL its float_count floats to
 * floats[k * float_stride …]. stride must be at least every instance's joint count and
 * float_stride its float count; transform_capacity and float_capacity are the arrays' sizes in
 * elements. Nothing is written unless every argument is valid. Two entries of one call must not
 * be the same instance. */
INBETWEEN_API inbetween_status inbetween_sample(inbetween_instance* const* instances,
                                                const double* times_s, size_t count,
                                                inbetween_transform* transforms, size_t stride,
                                                size_t transform_capacity, float* floats,
                                                size_t float_stride, size_t float_capacity);

/* ---------------------------------------------------------------------------------------------
 * Remote poses
 *
 * A connection is one TCP connection to a pose server, owned by a background thread the
 * connection starts: one thread, a socket and the latest frame of each subscription per
 * connection handle. That thread reads every frame as it arrives (decoding allocates the frame's
 * arrays there) and keeps only the latest of each subscription, so a caller that polls once per
 * engine frame never falls behind and never blocks: inbetween_poll copies the latest frame into
 * the caller's arrays (a short lock shared with that thread only, no allocation). Requests
 * (list, subscribe, change playback, unsubscribe) wait for the server's answer, at most the
 * request timeout (longer while a lost server is being reconnected). A lost server is reconnected
 * with back-off, and every subscription resumes at the clip time it had, with its playback as
 * last changed; subscription ids stay the same, and frame sequences start again at 0.
 * ------------------------------------------------------------------------------------------- */

typedef struct inbetween_connection inbetween_connection;

typedef struct inbetween_connect_options {
  uint32_t connect_timeout_ms; /* TCP connect and handshake (0: 3000) */
  uint32_t request_timeout_ms; /* each request's wait for its answer (0: 5000) */
  uint32_t max_attempts;       /* reconnect attempts in a row before giving up (0: forever) */
  const char* client_name;     /* for the server's log (NULL: "inbetween-c") */
} inbetween_connect_options;

/* host_port is "HOST:PORT" ("127.0.0.1:7450", "[::1]:7450"); options may be NULL. Blocks until
 * connected, at most the connect timeout. */
INBETWEEN_API inbetween_status inbetween_connect(const char* host_port,
                                                 const inbetween_connect_options* options,
                                                 inbetween_connection** out);
/* Stops the connection's thread and closes the socket (the server ends its subscriptions). While
 * the server is lost this waits for the reconnect attempt in progress: at most about a second
 * plus the connect timeout. */
INBETWEEN_API void inbetween_disconnect(inbetween_connection* connection);

/* The server's clips: *count of them; then each one's name and info by index, as of the last
 * inbetween_list_clips call. */
typedef struct inbetween_remote_clip_info {
  double duration_s;
  double start_time_s;
  uint32_t joint_count;
  uint32_t float_count;
} inbetween_remote_clip_info;
INBETWEEN_API inbetween_status inbetween_list_clips(inbetween_connection* connection,
                                                    uint32_t* count);
INBETWEEN_API inbetween_status inbetween_listed_clip(inbetween_connection* connection,
                                                     uint32_t index, char* name, size_t capacity,
                                                     size_t* length,
                                                     inbetween_remote_clip_info* info);

typedef enum inbetween_space {
  INBETWEEN_SPACE_LOCAL = 0, /* joint transforms relative to their parent */
  INBETWEEN_SPACE_MODEL = 1  /* joint transforms relative to the model's root */
} inbetween_space;

typedef struct inbetween_subscribe_options {
  const char* clip; /* "FILE-STEM/ANIMATION", as inbetween_listed_clip names it */
  inbetween_space space;
  const char* const* joints; /* joint_count joint names to receive, or NULL for every joint */
  uint32_t joint_count;
  double send_hz; /* frames per second to receive (0: every server tick) */
  inbetween_loop_mode loop;
  float rate;          /* clip seconds per server second */
  double start_time_s; /* clip time at the first tick */
  int paused;
} inbetween_subscribe_options;

/* Defaults: local space, every joint, every tick, loop, rate 1, from 0, playing. */
INBETWEEN_API void inbetween_subscribe_options_init(inbetween_subscribe_options* options);

/* Subscribes; *subscription is the id to poll, change and unsubscribe it by. */
INBETWEEN_API inbetween_status inbetween_subscribe(inbetween_connection* connection,
                                                   const inbetween_subscribe_options* options,
                                                   uint32_t* subscription);
INBETWEEN_API inbetween_status inbetween_unsubscribe(inbetween_connection* connection,
                                                     uint32_t subscription);

/* The skeleton of a subscription's frames: *joint_count joints in frame order, each one's name and
 * its parent's index among them (-1: none among them), and its rest transform. */
INBETWEEN_API inbetween_status inbetween_subscription_joint_count(inbetween_connection* connection,
                                                                  uint32_t subscription,
                                                                  uint32_t* joint_count,
                                                                  uint32_t* float_count);
INBETWEEN_API inbetween_status inbetween_subscription_joint(inbetween_connection* connection,
                                                            uint32_t subscription, uint32_t joint,
                                                            char* name, size_t capacity,
                                                            size_t* length, int32_t* parent,
                                                            inbetween_transform* rest);
INBETWEEN_API inbetween_status inbetween_subscription_float_name(inbetween_connection* connection,
                                                                 uint32_t subscription,
                                                                 uint32_t index, char* name,
                                                                 size_t capacity, size_t* length);

typedef struct inbetween_frame_info {
  uint64_t sequence;  /* 0, 1, … per subscription (starts again at 0 after a reconnect) */
  uint64_t tick;      /* the server tick it was sampled at */
  int64_t time_ns;    /* the server's monotonic clock at that tick, in nanoseconds */
  double clip_time_s; /* on the clip's own time line */
  uint32_t joint_count;
  uint32_t float_count;
  uint64_t reconnects; /* how many times the connection was re-established so far */
} inbetween_frame_info;

/* The latest frame of a subscription, if one arrived since the last poll of it: *fresh is 1 and
 * info, the joint transforms (in a local-space subscription;
 * in a model-space subscription 4x4 matrices instead, 16 floats each, column-major) and the floats
 * are written. *fresh is 0 when nothing new arrived (nothing else is written). Never blocks.
 * Capacities are in elements: transforms, floats (matrices) and floats; an output the
 * subscription does not use may be NULL. INBETWEEN_ERROR_CONNECTION once reconnecting gave up. */
INBETWEEN_API inbetween_status inbetween_poll(
    inbetween_connection* connection, uint32_t subscription, int* fresh, inbetween_frame_info* info,
    inbetween_transform* transforms, size_t transform_capacity, float* matrices,
    size_t matrix_float_capacity, float* floats, size_t float_capacity);

/* Pauses, seeks or changes the rate: each change applies when its flag is set. */
typedef struct inbetween_playback_change {
  int set_paused;
  int paused;
  int set_time;
  double time_s;
  int set_rate;
  float rate;
} inbetween_playback_change;
INBETWEEN_API inbetween_status inbetween_change_playback(inbetween_connection* connection,
                                                         uint32_t subscription,
                                                         const inbetween_playback_change* change);

#ifdef __cplusplus
}
#endif

#endif /* INBETWEEN_INBETWEEN_H */
