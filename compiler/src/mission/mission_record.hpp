#pragma once
// What a mission records while it flies and writes as mission.json: the modes entered (from
// the manager's transition log), tracking per mode segment, every event's answers, the
// touchdowns against the ground point the manager descended to, how each tick was answered,
// and a digest of every tick's command and true state (the bitwise comparison of drivers).
#include <cstdint>
#include <string>
#include <vector>

#include "epc/compiler/mission/mission.hpp"

namespace epc::compiler {

class MissionRecorder {
 public:
  MissionRecorder(const MissionSpec& spec, flight::MotionManager& mm, bool epc);
  void sent(std::size_t event, double t);
  void queue_full(std::uint32_t id, double t);
  /// After the manager's tick at t: its output, the true state before the plant moves, the
  /// reference it flew and the command.
  void tick(double t, const flight::MotionOutput& out, const Vec& truth, const StateReference& ref,
            const Vec& u);
  void finish(double t_end);
  std::string json(const MissionOptions& o, const flight::Controller& c,
                   const std::string& plant) const;
  std::string summary() const;
  /// mission_ticks.csv: per tick the time, mode, true and reference position and their
  /// distance (what the figures draw).
  const std::string& ticks_csv() const { return csv_; }

 private:
  struct Segment {
    flight::Mode mode = flight::Mode::kIdle;
    double start = 0.0, end = 0.0;
    flight::Cause cause = flight::Cause::kEvent;
    long event = -1;  // the mission event that caused it (-1: none)
    long ticks = 0, tracked = 0;
    double sq = 0.0, max = 0.0;
  };
  struct Answer {
    std::uint32_t id = 0;
    bool accepted = false;
    std::string refusal, reason, mode;
    double time = 0.0;
  };
  struct Touchdown {
    double time = 0.0;
    flight::Mode mode = flight::Mode::kIdle;
    Vec3 point, target;
    double vz = 0.0;      // true vertical speed when the motors stopped
    double height = 0.0;  // above the ground then
  };
  void answer(const flight::EventAnswer& a);

  const MissionSpec& spec_;
  flight::MotionManager& mm_;  // its answers are read here
  bool epc_;
  std::vector<Segment> segments_;
  std::vector<std::vector<Answer>> answers_;  // per mission event
  std::vector<double> sent_at_;
  std::vector<Touchdown> touchdowns_;
  long seen_transitions_ = 0;
  bool motors_ = false;
  Vec3 landing_target_ = Vec3::Zero();
  long ticks_ = 0, motors_off_ = 0, blind_ = 0, outcomes_[4] = {0, 0, 0, 0};
  std::uint64_t digest_ = 1469598103934665603ULL;
  std::string csv_;
};

}  // namespace epc::compiler
