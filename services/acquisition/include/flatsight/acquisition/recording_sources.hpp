#pragma once
/// The `recording` camera and speed sources: a recording (MCAP, docs/recording.md) played as the
/// camera and the velocimeter, through dds::RecordingPlayer. Frames and speed from one file share
/// one player, so they are published in their recorded interleaving; a speed recording in another
/// file gets a player (and a thread) of its own. Unlike the live sources these are not polled by
/// the service's workers: the recording sets the pace, so each player runs on its own thread and
/// hands every sample to a sink (the service's), in file order.

#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "flatsight/acquisition/config.hpp"
#include "flatsight/dds/recording_player.hpp"

namespace flatsight::acquisition {

/// What the players have done, summed over them.
struct PlaybackState {
  dds::PlaybackProgress progress;  ///< counts summed; position and duration of the frames' file
  bool active = false;             ///< a player is still playing
  bool failed = false;             ///< a player stopped on a read error (progress.last_error)
};

/// The playback of one configuration. See the file comment.
class RecordingPlayback {
 public:
  /// Opens the recordings of `config` for the sources that are `recording` (camera: topic
  /// flatsight/frames of camera.recording.file; speed: flatsight/speed of speed.recording.file,
  /// which defaults to the camera's). Null with *error = one line naming the config file, the key
  /// and what is wrong with the recording, when one cannot be played. Warnings (a truncated file)
  /// go to `warnings`.
  static std::unique_ptr<RecordingPlayback> open(const AcquisitionConfig& config, std::string* error,
                                                 std::vector<std::string>* warnings = nullptr);
  ~RecordingPlayback();  ///< stop()s and joins
  RecordingPlayback(const RecordingPlayback&) = delete;
  RecordingPlayback& operator=(const RecordingPlayback&) = delete;

  bool plays_frames() const { return frames_ != nullptr; }
  bool plays_speed() const { return speed_ != nullptr; }
  /// "recording:<file name>" of the frames' (else the speed's) file, for logs.
  std::string name() const;

  /// Starts every player on its own thread, delivering to `sink` (from several threads when the
  /// camera and the speed come from different files).
  void start(dds::PlaybackSink& sink);
  /// Ends the playback soon; idempotent. join() waits for the threads.
  void stop();
  void join();
  /// A strip profile for frame `frame_seq` arrived: its credit (flow control at rate max).
  void acknowledge(std::uint64_t frame_seq);
  /// True when the frames play at rate max with flow control (credits are expected).
  bool wants_credits() const;
  PlaybackState state() const;

 private:
  struct Player {
    dds::RecordingPlayer player;
    std::thread thread;
    std::atomic<bool> done{false};
    recording::McapStatus result;
  };
  RecordingPlayback() = default;

  std::vector<std::unique_ptr<Player>> players_;
  Player* frames_ = nullptr;  // the player of the frames, if any
  Player* speed_ = nullptr;   // the player of the speed (may be frames_)
  bool credits_ = false;
};

}  // namespace flatsight::acquisition
