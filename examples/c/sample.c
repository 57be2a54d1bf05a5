/* sample FILE ANIMATION TIMES [clamp|loop|pingpong]
 *
 * Prints, for one animation of a glTF file at the comma-separated TIMES (seconds), the JSON that
 * `inbetween sample FILE --animation ANIMATION --times=TIMES --loop MODE` prints, through the C
 * API only: every animated channel's value at each time, by the reference evaluator
 * (inbetween_clip_sample_channels). It also samples one instance per time with the batch
 * evaluator (inbetween_sample), the engine's way, and checks the two agree on every joint's
 * translation to 1e-4, so the example shows both halves of local sampling.
 *
 * Build against an installed prefix: cc sample.c $(pkg-config --cflags --libs inbetween) */
#include <inbetween/inbetween.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "json_out.h"

#define MAX_TIMES 256

static int check(inbetween_status status, const char* what) {
  if (status == INBETWEEN_OK) return 0;
  fprintf(stderr, "sample: %s: %s (%s)\n", what, inbetween_last_error(),
          inbetween_status_name(status));
  return 1;
}

static int parse_loop(const char* text, inbetween_loop_mode* loop) {
  if (strcmp(text, "clamp") == 0) *loop = INBETWEEN_LOOP_CLAMP;
  else if (strcmp(text, "loop") == 0) *loop = INBETWEEN_LOOP_LOOP;
  else if (strcmp(text, "pingpong") == 0) *loop = INBETWEEN_LOOP_PINGPONG;
  else return 1;
  return 0;
}

int main(int argc, char** argv) {
  inbetween_library* library = NULL;
  inbetween_loop_mode loop = INBETWEEN_LOOP_CLAMP;
  inbetween_clip_info info;
  double times[MAX_TIMES];
  size_t count = 0, value_count = 0, k;
  uint32_t clip, c;
  char name[256];
  float* values = NULL;
  inbetween_transform* poses = NULL;
  inbetween_instance* instances[MAX_TIMES];
  int failed = 0;
  const char* p;

  if (inbetween_abi_version() != INBETWEEN_ABI_VERSION) {
    fprintf(stderr, "sample: libinbetween has ABI %d, this program was built for %d\n",
            inbetween_abi_version(), INBETWEEN_ABI_VERSION);
    return 1;
  }
  if (argc < 4 || argc > 5 || (argc == 5 && parse_loop(argv[4], &loop))) {
    fprintf(stderr, "usage: sample FILE ANIMATION T1,T2,... [clamp|loop|pingpong]\n");
    return 2;
  }
  for (p = argv[3]; count < MAX_TIMES;) {
    char* end;
    times[count++] = strtod(p, &end);
    if (end == p || (*end != ',' && *end != '\0') || !isfinite(times[count - 1])) {
      fprintf(stderr, "sample: bad time list '%s'\n", argv[3]);
      return 2;
    }
    if (*end == '\0') break;
    p = end + 1;
  }

  if (check(inbetween_library_open(argv[1], &library), "open") ||
      check(inbetween_library_find_clip(library, argv[2], &clip), "animation") ||
      check(inbetween_clip_get_info(library, clip, &info), "clip info") ||
      check(inbetween_clip_name(library, clip, name, sizeof name, NULL), "clip name")) {
    inbetween_library_close(library);
    return 1;
  }
  for (c = 0; c < info.channel_count; ++c) {
    inbetween_channel channel;
    if (check(inbetween_clip_channel(library, clip, c, &channel), "channel")) return 1;
    value_count += channel.components;
  }
  values = malloc((value_count ? value_count : 1) * sizeof *values);
  poses = malloc(count * info.joint_count * sizeof *poses);
  if (!values || !poses) return 1;

  /* The engine's path: one instance per time, all sampled in one call. */
  for (k = 0; k < count; ++k) {
    if (check(inbetween_instance_create(library, clip, loop, &instances[k]), "instance")) return 1;
  }
  if (check(inbetween_sample(instances, times, count, poses, info.joint_count,
                             count * info.joint_count, NULL, 0, 0),
            "sample")) {
    return 1;
  }

  fputs("{\"animation\":", stdout);
  json_string(stdout, name);
  fputs(",\"duration\":", stdout);
  json_number(stdout, info.duration_s, 1);
  fputs(",\"samples\":[", stdout);
  for (k = 0; k < count && !failed; ++k) {
    size_t at = 0;
    if (check(inbetween_clip_sample_channels(library, clip, times[k], loop, values, value_count),
              "sample channels")) {
      return 1;
    }
    fputs(k ? ",{\"time\":" : "{\"time\":", stdout);
    json_number(stdout, times[k], 0);
    fputs(",\"channels\":[", stdout);
    for (c = 0; c < info.channel_count; ++c) {
      inbetween_channel channel;
      uint32_t i;
      char joint[256];
      if (check(inbetween_clip_channel(library, clip, c, &channel), "channel") ||
          check(inbetween_library_joint_name(library, channel.joint, joint, sizeof joint, NULL),
                "joint name")) {
        return 1;
      }
      printf("%s{\"node\":%u,\"name\":", c ? "," : "", channel.joint);
      json_string(stdout, joint);
      printf(",\"path\":\"%s\",\"value\":[", inbetween_channel_path_name(channel.path));
      for (i = 0; i < channel.components; ++i) {
        if (i) fputc(',', stdout);
        json_number(stdout, values[at + i], 1);
      }
      fputs("]}", stdout);
      if (channel.path == INBETWEEN_PATH_TRANSLATION) {
        const inbetween_transform* t = &poses[k * info.joint_count + channel.joint];
        for (i = 0; i < 3; ++i) {
          if (fabsf(t->translation[i] - values[at + i]) > 1e-4f) {
            fprintf(stderr, "sample: the batch evaluator disagrees at joint %u\n", channel.joint);
            failed = 1;
          }
        }
      }
      at += channel.components;
    }
    fputs("]}", stdout);
  }
  fputs("]}\n", stdout);

  for (k = 0; k < count; ++k) inbetween_instance_destroy(instances[k]);
  inbetween_library_close(library);
  free(values);
  free(poses);
  return failed;
}
