/* watch HOST:PORT CLIP COUNT
 *
 * Subscribes to CLIP on a pose server and prints its frames as the JSON lines
 * `inbetween client watch CLIP --server HOST:PORT --json` prints, through the C API only, the way
 * an engine's frame loop uses it: poll once per (here 1 ms) "frame", never blocking, and print
 * what is new. inbetween_poll keeps only the latest frame, so a poller slower than the server's
 * tick skips frames, as a renderer should; every printed frame has its own sequence number. Stops
 * after the frame with sequence COUNT - 1, or after 10 seconds without it (exit status 1).
 *
 * Build against an installed prefix: cc watch.c $(pkg-config --cflags --libs inbetween) */
#define _POSIX_C_SOURCE 199309L
#include <inbetween/inbetween.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "json_out.h"

static int check(inbetween_status status, const char* what) {
  if (status == INBETWEEN_OK) return 0;
  fprintf(stderr, "watch: %s: %s (%s)\n", what, inbetween_last_error(),
          inbetween_status_name(status));
  return 1;
}

/* The name of a subscription's joint or float k, into a caller buffer. */
static char* joint_name(inbetween_connection* c, uint32_t sub, uint32_t k, char* buffer, size_t n) {
  return check(inbetween_subscription_joint(c, sub, k, buffer, n, NULL, NULL, NULL), "joint")
             ? NULL
             : buffer;
}

static void print_triple(const float* v) {
  int i;
  fputc('[', stdout);
  for (i = 0; i < 3; ++i) {
    if (i) fputc(',', stdout);
    json_number(stdout, v[i], 1);
  }
  fputc(']', stdout);
}

int main(int argc, char** argv) {
  inbetween_connection* connection = NULL;
  inbetween_subscribe_options options;
  uint32_t sub, joints, floats, k;
  unsigned long long count;
  inbetween_transform* transforms;
  float* values;
  char name[256];
  struct timespec pause = {0, 1000000};
  long polls;

  if (argc != 4 || (count = strtoull(argv[3], NULL, 10)) == 0) {
    fprintf(stderr, "usage: watch HOST:PORT CLIP COUNT\n");
    return 2;
  }
  if (check(inbetween_connect(argv[1], NULL, &connection), "connect")) return 1;
  inbetween_subscribe_options_init(&options);
  options.clip = argv[2];
  if (check(inbetween_subscribe(connection, &options, &sub), "subscribe") ||
      check(inbetween_subscription_joint_count(connection, sub, &joints, &floats), "joints")) {
    inbetween_disconnect(connection);
    return 1;
  }
  /* The caller owns every buffer: sized once from the skeleton, reused every frame. */
  transforms = malloc((joints ? joints : 1) * sizeof *transforms);
  values = malloc((floats ? floats : 1) * sizeof *values);
  if (!transforms || !values) return 1;

  for (polls = 0; polls < 10000; ++polls) {
    inbetween_frame_info info;
    int fresh = 0;
    if (check(inbetween_poll(connection, sub, &fresh, &info, transforms, joints, NULL, 0, values,
                             floats),
              "poll")) {
      break;
    }
    if (!fresh) {
      nanosleep(&pause, NULL);
      continue;
    }
    fputs("{\"clip\":", stdout);
    json_string(stdout, argv[2]);
    printf(",\"sequence\":%llu,\"clip_time\":", (unsigned long long)info.sequence);
    json_number(stdout, info.clip_time_s, 0);
    fputs(",\"joints\":[", stdout);
    for (k = 0; k < info.joint_count; ++k) {
      if (!joint_name(connection, sub, k, name, sizeof name)) return 1;
      fputs(k ? ",{\"name\":" : "{\"name\":", stdout);
      json_string(stdout, name);
      fputs(",\"translation\":", stdout);
      print_triple(transforms[k].translation);
      fputs(",\"rotation\":[", stdout);
      for (int i = 0; i < 4; ++i) {
        if (i) fputc(',', stdout);
        json_number(stdout, transforms[k].rotation[i], 1);
      }
      fputs("],\"scale\":", stdout);
      print_triple(transforms[k].scale);
      fputc('}', stdout);
    }
    printf("],\"tick\":%llu,\"time_ns\":%lld,\"floats\":{", (unsigned long long)info.tick,
           (long long)info.time_ns);
    for (k = 0; k < info.float_count; ++k) {
      if (check(inbetween_subscription_float_name(connection, sub, k, name, sizeof name, NULL),
                "float name")) {
        return 1;
      }
      if (k) fputc(',', stdout);
      json_string(stdout, name);
      fputc(':', stdout);
      json_number(stdout, values[k], 1);
    }
    fputs("}}\n", stdout);
    fflush(stdout);
    if (info.sequence + 1 >= count) {
      inbetween_disconnect(connection);
      free(transforms);
      free(values);
      return 0;
    }
  }
  fprintf(stderr, "watch: no frame %llu in time\n", count - 1);
  inbetween_disconnect(connection);
  return 1;
}
