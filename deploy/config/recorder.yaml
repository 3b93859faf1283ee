# flatsight-recorder: example configuration (every key and its default: docs/recording.md).
# Relative paths are taken from this file's directory.

recordings_dir: /var/lib/flatsight/recordings   # every file the recorder writes or plays is in here
topics: [flatsight/frames, flatsight/speed]      # recorded when a start names none (any flatsight topic)
mode: manual                  # manual | per-strip (a file from each strip's head event to its tail)
pre_trigger_s: 0              # seconds kept (compressed) in memory while idle; 0: off. E.g. 10
pre_trigger_max_mb: 1024      # bound of that buffer

compression:
  workers: 2                  # threads compressing frames (ISA-L igzip, zlib streams)
  level: 1                    # igzip level 0..3
  backlog: 8                  # frames waiting for or in compression; beyond: stored RAW (counted)
  nice: 10                    # niceness of these threads: receiving and writing go first (0..19)

queue:
  items: 256                  # samples waiting for the writer thread; beyond: dropped (counted)
  max_mb: 512                 # their bytes
  dds_frames: 32              # the DDS reader's frame queue (drop oldest, counted), as deep as the writer's history
  dds_samples: 256            # the DDS reader's queue of every other topic

receive:
  rt_priority: 1              # SCHED_FIFO of the DDS thread taking the frames (0: off): above builds and
                              # compression, below the chain (10-20); needs the unit's LimitRTPRIO=1

rotate:
  max_mb: 0                   # a new part (_partN) once the file reaches this size; 0: never
  max_s: 0                    # a new part after this many seconds; 0: never
min_free_mb: 1024             # below this free space: no start, and a recording stops (error in the status)
quota_mb: 0                   # the directory's .mcap files above this: oldest deleted after each file; 0: off

file:
  chunk_size_kb: 4096         # a crash loses at most the chunk being filled
  fsync: none                 # none | every_chunk (a power loss then loses at most that chunk)
  drop_behind: true           # write the file out and drop it from the page cache behind the writer
  direct_io: false            # O_DIRECT where the file system allows: less CPU, but each chunk waits for the disk

calibration: ""               # calibration file recorded as flatsight.calibration (e.g. calibration.yaml)
configs: {}                   # service: configuration file, each recorded as flatsight.config.<service>
#  acquisition: acquisition.yaml
#  extraction: extraction.yaml

playback:                     # START_PLAYBACK (`flatsight record play FILE --rate R|max`)
  flow_window: 2              # rate max: frames without their strip profile before the next waits; 0: none
  credit_timeout_s: 2.0       # rate max: the longest wait for a frame's strip profile
  frames: raw                 # raw: frames stored zlib are inflated; stored: published as stored (zlib), for readers that inflate

status_period_ms: 1000        # flatsight/recorder/status at least this often (and on every change)
health:
  period_ms: 1000
