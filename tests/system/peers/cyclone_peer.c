/* cyclone_peer: flatsight topics through another vendor's DDS, Eclipse Cyclone DDS (C API), for
 * tests/system/cyclone_interop_test.cpp. Built from IDL compiled by Cyclone's idlc at build time;
 * shares no code with flatsight.
 *
 *   cyclone_peer read TOPIC --domain D [--count N] [--timeout S]
 *       TOPIC: flatsight/flatness_profiles, flatsight/strip_profiles, flatsight/strip_events or
 *       flatsight/health. Reads with flatsight's QoS for the topic (services/common/src/topics.cpp)
 *       and prints one JSON object per sample with the field names and formats of `flatsight echo`
 *       (numbers exact, e.g. a float as the 17 digits of its double value; NaN and infinities as
 *       null; enums by name; health counters as {name: value}; a strip event's map as map_cells).
 *       Reports on stderr each change of the number of matched writers:
 *       "cyclone_peer: matched N writer(s) on TOPIC". Stops after N samples, after S seconds
 *       (exit 1 if fewer than N arrived) or on SIGINT/SIGTERM (exit 0).
 *   cyclone_peer write-command --domain D --id N --action START_RECORDING|STOP_RECORDING
 *                              --file F --origin O
 *       Waits up to 20 s for a reader of flatsight/recorder/command (exit 3 if none), writes one
 *       RecorderCommand, waits for it to be acknowledged and lingers 2 s.
 *
 * The network comes from CYCLONEDDS_URI, as for any Cyclone DDS application. Exit 2: bad usage or
 * DDS error. */
#define _POSIX_C_SOURCE 200809L /* sigtimedwait, pthread_sigmask, clock_gettime */

#include <errno.h>
#include <inttypes.h>
#include <math.h>
#include <pthread.h>
#include <signal.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "dds/dds.h"

#include "FlatnessProfile.h"
#include "Health.h"
#include "Recorder.h"
#include "StripEvent.h"
#include "StripProfile.h"

/* ---- JSON, written as flatsight::dds::to_json writes it -------------------------------------- */

/* One JSON object being written: puts the commas between members. */
typedef struct {
  FILE* out;
  int members;
} json_object;

static void json_begin(json_object* o, FILE* out) {
  o->out = out;
  o->members = 0;
  fputc('{', out);
}

static void json_end(json_object* o) { fputc('}', o->out); }

static void json_string_value(FILE* out, const char* s) {
  fputc('"', out);
  for (const unsigned char* p = (const unsigned char*)s; *p != '\0'; ++p) {
    switch (*p) {
      case '"': fputs("\\\"", out); break;
      case '\\': fputs("\\\\", out); break;
      case '\b': fputs("\\b", out); break;
      case '\f': fputs("\\f", out); break;
      case '\n': fputs("\\n", out); break;
      case '\r': fputs("\\r", out); break;
      case '\t': fputs("\\t", out); break;
      default:
        if (*p < 0x20) {
          fprintf(out, "\\u%04x", (unsigned)*p);
        } else {
          fputc(*p, out);
        }
    }
  }
  fputc('"', out);
}

static void json_key(json_object* o, const char* key) {
  if (o->members++ > 0) fputc(',', o->out);
  json_string_value(o->out, key);
  fputc(':', o->out);
}

/* %.17g reads back as the same double; JSON has no NaN or infinity: flatsight writes null. */
static void json_number_value(FILE* out, double v) {
  if (isfinite(v)) {
    fprintf(out, "%.17g", v);
  } else {
    fputs("null", out);
  }
}

static void json_number(json_object* o, const char* key, double v) {
  json_key(o, key);
  json_number_value(o->out, v);
}

static void json_u64(json_object* o, const char* key, uint64_t v) {
  json_key(o, key);
  fprintf(o->out, "%" PRIu64, v);
}

static void json_i64(json_object* o, const char* key, int64_t v) {
  json_key(o, key);
  fprintf(o->out, "%" PRId64, v);
}

static void json_bool(json_object* o, const char* key, bool v) {
  json_key(o, key);
  fputs(v ? "true" : "false", o->out);
}

static void json_string(json_object* o, const char* key, const char* v) {
  json_key(o, key);
  json_string_value(o->out, v);
}

static void json_floats(json_object* o, const char* key, const dds_sequence_float* s) {
  json_key(o, key);
  fputc('[', o->out);
  for (uint32_t i = 0; i < s->_length; ++i) {
    if (i > 0) fputc(',', o->out);
    json_number_value(o->out, (double)s->_buffer[i]);
  }
  fputc(']', o->out);
}

static void json_octets(json_object* o, const char* key, const dds_sequence_octet* s) {
  json_key(o, key);
  fputc('[', o->out);
  for (uint32_t i = 0; i < s->_length; ++i) {
    if (i > 0) fputc(',', o->out);
    fprintf(o->out, "%u", (unsigned)s->_buffer[i]);
  }
  fputc(']', o->out);
}

/* ---- the topic types ----------------------------------------------------------------------- */

static const char* defect_name(flatsight_idl_DefectClass d) {
  switch (d) {
    case flatsight_idl_FLAT: return "FLAT";
    case flatsight_idl_TILT: return "TILT";
    case flatsight_idl_WAVY_EDGE_LEFT: return "WAVY_EDGE_LEFT";
    case flatsight_idl_WAVY_EDGE_RIGHT: return "WAVY_EDGE_RIGHT";
    case flatsight_idl_WAVY_EDGES_BOTH: return "WAVY_EDGES_BOTH";
    case flatsight_idl_CENTRE_BUCKLE: return "CENTRE_BUCKLE";
    case flatsight_idl_QUARTER_BUCKLE: return "QUARTER_BUCKLE";
    case flatsight_idl_HERRINGBONE_MIXED: return "HERRINGBONE_MIXED";
    case flatsight_idl_UNKNOWN: return "UNKNOWN";
  }
  return "?";
}

static const char* health_state_name(flatsight_idl_HealthState s) {
  switch (s) {
    case flatsight_idl_STARTING: return "STARTING";
    case flatsight_idl_OK: return "OK";
    case flatsight_idl_WARNING: return "WARNING";
    case flatsight_idl_ERROR: return "ERROR";
    case flatsight_idl_STOPPING: return "STOPPING";
  }
  return "?";
}

static void print_strip_profile(FILE* out, const void* sample) {
  const flatsight_idl_StripProfile* p = sample;
  json_object o;
  json_begin(&o, out);
  json_u64(&o, "frame_seq", p->frame_seq);
  json_i64(&o, "stamp_ns", p->stamp_ns);
  json_floats(&o, "x_mm", &p->x_mm);
  json_floats(&o, "z_mm", &p->z_mm);
  json_octets(&o, "valid", &p->valid);
  json_bool(&o, "strip_present", p->strip_present);
  json_number(&o, "left_edge_mm", p->left_edge_mm);
  json_number(&o, "right_edge_mm", p->right_edge_mm);
  json_number(&o, "quality", p->quality);
  json_u64(&o, "columns_found", p->columns_found);
  json_u64(&o, "gaps_filled", p->gaps_filled);
  json_u64(&o, "splines_removed", p->splines_removed);
  json_number(&o, "residual_px", p->residual_px);
  json_number(&o, "processing_us", p->processing_us);
  json_end(&o);
}

static void print_flatness_profile(FILE* out, const void* sample) {
  const flatsight_idl_FlatnessProfile* p = sample;
  json_object o;
  json_begin(&o, out);
  json_string(&o, "strip_id", p->strip_id);
  json_u64(&o, "interval", p->interval);
  json_number(&o, "start_m", p->start_m);
  json_number(&o, "end_m", p->end_m);
  json_i64(&o, "start_stamp_ns", p->start_stamp_ns);
  json_i64(&o, "end_stamp_ns", p->end_stamp_ns);
  json_u64(&o, "frames", p->frames);
  json_floats(&o, "fibre_x_mm", &p->fibre_x_mm);
  json_floats(&o, "iunits", &p->iunits);
  json_floats(&o, "steepness_pct", &p->steepness_pct);
  json_octets(&o, "fibre_valid", &p->fibre_valid);
  json_floats(&o, "zone_iunits", &p->zone_iunits);
  json_floats(&o, "shape_coefficients", &p->shape_coefficients);
  json_string(&o, "defect", defect_name(p->defect));
  json_number(&o, "max_iunits", p->max_iunits);
  json_u64(&o, "quality_flags", p->quality_flags);
  json_number(&o, "quality", p->quality);
  json_number(&o, "coverage", p->coverage);
  json_u64(&o, "points_interpolated", p->points_interpolated);
  json_u64(&o, "points_despiked", p->points_despiked);
  json_u64(&o, "fibres_invalid", p->fibres_invalid);
  json_number(&o, "rigid_motion_mm", p->rigid_motion_mm);
  json_u64(&o, "rigid_reference_fibres", p->rigid_reference_fibres);
  json_number(&o, "defect_score", p->defect_score);
  json_end(&o);
}

static void print_strip_event(FILE* out, const void* sample) {
  const flatsight_idl_StripEvent* e = sample;
  json_object o;
  json_begin(&o, out);
  json_string(&o, "kind", e->kind == flatsight_idl_HEAD_IN ? "HEAD_IN" : "TAIL_OUT");
  json_string(&o, "strip_id", e->strip_id);
  json_i64(&o, "stamp_ns", e->stamp_ns);
  json_number(&o, "length_m", e->length_m);
  json_number(&o, "width_mm", e->width_mm);
  json_u64(&o, "intervals", e->intervals);
  json_number(&o, "mean_abs_iunits", e->mean_abs_iunits);
  json_number(&o, "max_iunits", e->max_iunits);
  json_u64(&o, "map_rows", e->map_rows);
  json_u64(&o, "map_cols", e->map_cols);
  json_u64(&o, "map_cells", e->map_iunits._length);
  json_end(&o);
}

static void print_health(FILE* out, const void* sample) {
  const flatsight_idl_Health* h = sample;
  json_object o;
  json_begin(&o, out);
  json_string(&o, "service", h->service);
  json_string(&o, "host", h->host);
  json_u64(&o, "pid", h->pid);
  json_i64(&o, "stamp_ns", h->stamp_ns);
  json_string(&o, "state", health_state_name(h->state));
  json_string(&o, "message", h->message);
  json_key(&o, "counters");
  {
    /* Name i has value i; a name given twice keeps its last value, as in a JSON object built by
     * assigning the pairs in order. */
    const uint32_t n = h->counter_names._length < h->counter_values._length ? h->counter_names._length
                                                                           : h->counter_values._length;
    json_object counters;
    json_begin(&counters, out);
    for (uint32_t i = 0; i < n; ++i) {
      bool later = false;
      for (uint32_t j = i + 1; j < n && !later; ++j) {
        later = strcmp(h->counter_names._buffer[i], h->counter_names._buffer[j]) == 0;
      }
      if (!later) json_u64(&counters, h->counter_names._buffer[i], h->counter_values._buffer[i]);
    }
    json_end(&counters);
  }
  json_number(&o, "processing_p50_us", h->processing_p50_us);
  json_number(&o, "processing_p99_us", h->processing_p99_us);
  json_number(&o, "latency_p50_us", h->latency_p50_us);
  json_number(&o, "latency_p99_us", h->latency_p99_us);
  json_end(&o);
}

/* flatsight's QoS classes (services/common/src/topics.cpp): what a reader must ask for to match. */
typedef struct {
  const char* topic;
  const dds_topic_descriptor_t* descriptor;
  dds_reliability_kind_t reliability;
  dds_durability_kind_t durability;
  int32_t depth;
  bool liveliness_3s; /* health: automatic liveliness, 3 s lease */
  void (*print)(FILE* out, const void* sample);
} topic_spec;

static const topic_spec kTopics[] = {
    {"flatsight/flatness_profiles", &flatsight_idl_FlatnessProfile_desc, DDS_RELIABILITY_RELIABLE,
     DDS_DURABILITY_TRANSIENT_LOCAL, 64, false, print_flatness_profile},
    {"flatsight/strip_events", &flatsight_idl_StripEvent_desc, DDS_RELIABILITY_RELIABLE,
     DDS_DURABILITY_TRANSIENT_LOCAL, 64, false, print_strip_event},
    {"flatsight/strip_profiles", &flatsight_idl_StripProfile_desc, DDS_RELIABILITY_RELIABLE,
     DDS_DURABILITY_VOLATILE, 32, false, print_strip_profile},
    {"flatsight/health", &flatsight_idl_Health_desc, DDS_RELIABILITY_BEST_EFFORT, DDS_DURABILITY_VOLATILE,
     8, true, print_health},
};

/* ---- the command line ---------------------------------------------------------------------- */

static int usage(void) {
  fprintf(stderr,
          "usage: cyclone_peer read TOPIC --domain D [--count N] [--timeout S]\n"
          "       cyclone_peer write-command --domain D --id N --action START_RECORDING|STOP_RECORDING "
          "--file F --origin O\n");
  return 2;
}

/* The value after option `name` in argv[first..argc), or NULL. */
static const char* option(int argc, char** argv, int first, const char* name) {
  for (int i = first; i + 1 < argc; ++i) {
    if (strcmp(argv[i], name) == 0) return argv[i + 1];
  }
  return NULL;
}

/* Every argument from argv[first] on must be a known option followed by its value. */
static bool options_valid(int argc, char** argv, int first, const char* const* known) {
  for (int i = first; i < argc; i += 2) {
    bool found = false;
    for (const char* const* k = known; *k != NULL && !found; ++k) found = strcmp(argv[i], *k) == 0;
    if (!found || i + 1 >= argc) {
      fprintf(stderr, "cyclone_peer: unexpected argument '%s'\n", argv[i]);
      return false;
    }
  }
  return true;
}

static bool parse_long(const char* text, long long min, long long max, long long* value) {
  if (text == NULL) return false;
  char* end = NULL;
  errno = 0;
  const long long v = strtoll(text, &end, 10);
  if (errno != 0 || end == text || *end != '\0' || v < min || v > max) return false;
  *value = v;
  return true;
}

static bool parse_seconds(const char* text, double* value) {
  if (text == NULL) return false;
  char* end = NULL;
  const double v = strtod(text, &end);
  if (end == text || *end != '\0' || !(v >= 0.0)) return false;
  *value = v;
  return true;
}

static bool parse_domain(int argc, char** argv, int first, dds_domainid_t* domain) {
  long long d = 0;
  if (!parse_long(option(argc, argv, first, "--domain"), 0, 232, &d)) {
    fprintf(stderr, "cyclone_peer: --domain: expected an integer in [0, 232]\n");
    return false;
  }
  *domain = (dds_domainid_t)d;
  return true;
}

static double now_s(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return (double)t.tv_sec + (double)t.tv_nsec * 1e-9;
}

/* SIGINT and SIGTERM are blocked before DDS starts its threads, and polled in the main loop. */
static sigset_t termination_signals(void) {
  sigset_t set;
  sigemptyset(&set);
  sigaddset(&set, SIGINT);
  sigaddset(&set, SIGTERM);
  return set;
}

static bool termination_requested(const sigset_t* set) {
  const struct timespec zero = {0, 0};
  return sigtimedwait(set, NULL, &zero) > 0;
}

static int read_topic(const topic_spec* spec, dds_domainid_t domain, long long count, double timeout_s) {
  const sigset_t signals = termination_signals();
  pthread_sigmask(SIG_BLOCK, &signals, NULL);

  const dds_entity_t participant = dds_create_participant(domain, NULL, NULL);
  if (participant < 0) {
    fprintf(stderr, "cyclone_peer: cannot create a participant on domain %d: %s\n", (int)domain,
            dds_strretcode(participant));
    return 2;
  }
  int status = 2;
  dds_qos_t* qos = dds_create_qos();
  dds_qset_reliability(qos, spec->reliability, DDS_MSECS(100));
  dds_qset_durability(qos, spec->durability);
  dds_qset_history(qos, DDS_HISTORY_KEEP_LAST, spec->depth);
  if (spec->liveliness_3s) dds_qset_liveliness(qos, DDS_LIVELINESS_AUTOMATIC, DDS_SECS(3));
  const dds_entity_t topic = dds_create_topic(participant, spec->descriptor, spec->topic, NULL, NULL);
  const dds_entity_t reader = topic < 0 ? topic : dds_create_reader(participant, topic, qos, NULL);
  dds_delete_qos(qos);
  if (reader < 0) {
    fprintf(stderr, "cyclone_peer: cannot read %s: %s\n", spec->topic, dds_strretcode(reader));
    dds_delete(participant);
    return 2;
  }
  const dds_entity_t waitset = dds_create_waitset(participant);
  const dds_entity_t readable = dds_create_readcondition(reader, DDS_ANY_STATE);
  dds_set_status_mask(reader, DDS_SUBSCRIPTION_MATCHED_STATUS);
  dds_waitset_attach(waitset, readable, 0);
  dds_waitset_attach(waitset, reader, 0);

  enum { kBatch = 16 };
  long long printed = 0;
  uint32_t matched = 0;
  const double start = now_s();
  while (true) {
    if (termination_requested(&signals)) {
      status = 0;
      break;
    }
    if (timeout_s > 0.0 && now_s() - start > timeout_s) {
      fprintf(stderr, "cyclone_peer: %lld sample(s) of %s within %.1f s\n", printed, spec->topic, timeout_s);
      status = count > 0 && printed < count ? 1 : 0;
      break;
    }
    dds_waitset_wait(waitset, NULL, 0, DDS_MSECS(100));

    dds_subscription_matched_status_t m;
    if (dds_get_subscription_matched_status(reader, &m) == DDS_RETCODE_OK && m.current_count != matched) {
      matched = m.current_count;
      fprintf(stderr, "cyclone_peer: matched %u writer(s) on %s\n", (unsigned)matched, spec->topic);
    }

    void* samples[kBatch] = {NULL};
    dds_sample_info_t infos[kBatch];
    const dds_return_t n = dds_take(reader, samples, infos, kBatch, kBatch);
    if (n < 0) {
      fprintf(stderr, "cyclone_peer: take on %s: %s\n", spec->topic, dds_strretcode(n));
      break;
    }
    for (dds_return_t i = 0; i < n && (count == 0 || printed < count); ++i) {
      if (!infos[i].valid_data) continue;
      spec->print(stdout, samples[i]);
      fputc('\n', stdout);
      fflush(stdout);
      ++printed;
    }
    if (n > 0) dds_return_loan(reader, samples, n);
    if (count > 0 && printed >= count) {
      status = 0;
      break;
    }
  }
  dds_delete(participant);
  return status;
}

static int write_command(dds_domainid_t domain, uint64_t id, flatsight_idl_RecorderAction action,
                         const char* file, const char* origin) {
  const char* topic_name = "flatsight/recorder/command";
  const dds_entity_t participant = dds_create_participant(domain, NULL, NULL);
  if (participant < 0) {
    fprintf(stderr, "cyclone_peer: cannot create a participant on domain %d: %s\n", (int)domain,
            dds_strretcode(participant));
    return 2;
  }
  dds_qos_t* qos = dds_create_qos();
  dds_qset_reliability(qos, DDS_RELIABILITY_RELIABLE, DDS_MSECS(100));
  dds_qset_durability(qos, DDS_DURABILITY_VOLATILE);
  dds_qset_history(qos, DDS_HISTORY_KEEP_LAST, 16);
  /* Plain CDR, the one encoding every XTypes implementation reads for a @final type. */
  const dds_data_representation_id_t xcdr1[] = {DDS_DATA_REPRESENTATION_XCDR1};
  dds_qset_data_representation(qos, 1, xcdr1);
  const dds_entity_t topic = dds_create_topic(participant, &flatsight_idl_RecorderCommand_desc, topic_name, NULL, NULL);
  const dds_entity_t writer = topic < 0 ? topic : dds_create_writer(participant, topic, qos, NULL);
  dds_delete_qos(qos);
  if (writer < 0) {
    fprintf(stderr, "cyclone_peer: cannot write %s: %s\n", topic_name, dds_strretcode(writer));
    dds_delete(participant);
    return 2;
  }

  dds_publication_matched_status_t m = {0};
  const double start = now_s();
  while (now_s() - start < 20.0) {
    if (dds_get_publication_matched_status(writer, &m) == DDS_RETCODE_OK && m.current_count > 0) break;
    dds_sleepfor(DDS_MSECS(20));
  }
  if (m.current_count == 0) {
    fprintf(stderr, "cyclone_peer: no reader matched on %s within 20 s\n", topic_name);
    dds_delete(participant);
    return 3;
  }
  fprintf(stderr, "cyclone_peer: matched %u reader(s) on %s\n", (unsigned)m.current_count, topic_name);

  flatsight_idl_RecorderCommand command;
  memset(&command, 0, sizeof command);
  command.command_id = id;
  command.action = action;
  snprintf(command.file, sizeof command.file, "%s", file);
  command.playback_rate = 1.0;
  snprintf(command.origin, sizeof command.origin, "%s", origin);
  dds_return_t rc = dds_write(writer, &command);
  if (rc == DDS_RETCODE_OK) rc = dds_wait_for_acks(writer, DDS_SECS(10));
  if (rc != DDS_RETCODE_OK) {
    fprintf(stderr, "cyclone_peer: writing on %s: %s\n", topic_name, dds_strretcode(rc));
  } else {
    fprintf(stderr, "cyclone_peer: command %" PRIu64 " written and acknowledged\n", id);
  }
  /* The readers see the writer go only after they had the sample. */
  dds_sleepfor(DDS_SECS(2));
  dds_delete(participant);
  return rc == DDS_RETCODE_OK ? 0 : 2;
}

int main(int argc, char** argv) {
  if (argc < 2) return usage();
  dds_domainid_t domain = 0;
  if (strcmp(argv[1], "read") == 0) {
    static const char* const known[] = {"--domain", "--count", "--timeout", NULL};
    if (argc < 3 || !options_valid(argc, argv, 3, known) || !parse_domain(argc, argv, 3, &domain)) return usage();
    const topic_spec* spec = NULL;
    for (size_t i = 0; i < sizeof kTopics / sizeof kTopics[0]; ++i) {
      if (strcmp(argv[2], kTopics[i].topic) == 0) spec = &kTopics[i];
    }
    if (spec == NULL) {
      fprintf(stderr, "cyclone_peer: cannot read '%s' (see the usage in cyclone_peer.c)\n", argv[2]);
      return 2;
    }
    long long count = 0;
    double timeout_s = 0.0;
    const char* count_text = option(argc, argv, 3, "--count");
    const char* timeout_text = option(argc, argv, 3, "--timeout");
    if ((count_text != NULL && !parse_long(count_text, 1, INT64_MAX, &count)) ||
        (timeout_text != NULL && !parse_seconds(timeout_text, &timeout_s))) {
      fprintf(stderr, "cyclone_peer: --count: expected a positive integer; --timeout: seconds\n");
      return 2;
    }
    return read_topic(spec, domain, count, timeout_s);
  }
  if (strcmp(argv[1], "write-command") == 0) {
    static const char* const known[] = {"--domain", "--id", "--action", "--file", "--origin", NULL};
    if (!options_valid(argc, argv, 2, known) || !parse_domain(argc, argv, 2, &domain)) return usage();
    long long id = 0;
    const char* action_text = option(argc, argv, 2, "--action");
    const char* file = option(argc, argv, 2, "--file");
    const char* origin = option(argc, argv, 2, "--origin");
    if (!parse_long(option(argc, argv, 2, "--id"), 0, INT64_MAX, &id) || action_text == NULL || file == NULL ||
        origin == NULL) {
      return usage();
    }
    flatsight_idl_RecorderAction action;
    if (strcmp(action_text, "START_RECORDING") == 0) {
      action = flatsight_idl_START_RECORDING;
    } else if (strcmp(action_text, "STOP_RECORDING") == 0) {
      action = flatsight_idl_STOP_RECORDING;
    } else {
      fprintf(stderr, "cyclone_peer: --action: expected START_RECORDING or STOP_RECORDING\n");
      return 2;
    }
    return write_command(domain, (uint64_t)id, action, file, origin);
  }
  return usage();
}
