#include "mission_record.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>

#include "epc/compiler/json.hpp"

namespace epc::compiler {
namespace {

using flight::Mode;

void fnv(std::uint64_t& h, double v) {
  unsigned char b[sizeof v];
  std::memcpy(b, &v, sizeof v);
  for (unsigned char c : b) {
    h ^= c;
    h *= 1099511628211ULL;
  }
}

void vec3(JsonWriter& w, const Vec3& v) {
  w.begin_array().value(v(0)).value(v(1)).value(v(2)).end_array();
}

}  // namespace

MissionRecorder::MissionRecorder(const MissionSpec& spec, flight::MotionManager& mm, bool epc)
    : spec_(spec), mm_(mm), epc_(epc) {
  answers_.resize(spec.events.size());
  sent_at_.assign(spec.events.size(), -1.0);
  Segment idle;
  idle.mode = Mode::kIdle;
  segments_.push_back(idle);
  csv_ = "t,mode,x,y,z,x_ref,y_ref,z_ref,error\n";
  csv_.reserve(static_cast<std::size_t>(spec.duration * 100.0 + 2.0) * 96);
}

void MissionRecorder::sent(std::size_t event, double t) {
  sent_at_[event] = t;
}

void MissionRecorder::queue_full(std::uint32_t id, double t) {
  Answer a;
  a.id = id;
  a.refusal = "queue_full";
  a.reason = "the manager's event queue was full";
  a.time = t;
  a.mode = flight::to_string(mm_.mode());
  answers_[id / 1000 - 1].push_back(a);
}

void MissionRecorder::answer(const flight::EventAnswer& e) {
  Answer a;
  a.id = e.id;
  a.accepted = e.accepted;
  a.refusal = e.accepted ? "" : flight::to_string(e.refusal);
  a.reason = e.reason;
  a.time = e.time;
  a.mode = flight::to_string(e.mode);
  answers_[e.id / 1000 - 1].push_back(a);
}

void MissionRecorder::tick(double t, const flight::MotionOutput& out, const Vec& truth,
                           const StateReference& ref, const Vec& u) {
  ++ticks_;
  flight::EventAnswer a;
  while (mm_.poll_answer(a)) answer(a);
  const Mode before = segments_.back().mode;
  const long total = mm_.total_transitions();
  const int fresh = static_cast<int>(total - seen_transitions_);
  // A tick makes a few transitions at most; the log ring keeps far more.
  for (int i = std::max(0, mm_.transitions() - fresh); i < mm_.transitions(); ++i) {
    const flight::Transition& tr = mm_.transition(i);
    segments_.back().end = tr.time;
    Segment s;
    s.mode = tr.to;
    s.start = tr.time;
    s.cause = tr.cause;
    s.event = tr.cause == flight::Cause::kEvent ? static_cast<long>(tr.event_id / 1000) - 1 : -1;
    segments_.push_back(s);
    if (tr.to == Mode::kLand || tr.to == Mode::kEmergency) {
      // Where the manager descends to: the end of the reference it just queued.
      StateReference end;
      mm_.reference().sample(t + 1e6, end);
      landing_target_ = end.p;
    }
  }
  seen_transitions_ = total;
  Segment& seg = segments_.back();
  ++seg.ticks;
  if (out.motors) {
    const double e = (truth.head<3>() - ref.p).norm();
    seg.sq += e * e;
    seg.max = std::max(seg.max, e);
    ++seg.tracked;
  }
  if (motors_ && !out.motors) {
    Touchdown d;
    d.time = t;
    d.mode = before == Mode::kIdle ? Mode::kLand : before;
    // The motors stop here; the vehicle comes to rest on the ground below (ground_contact).
    d.point = Vec3(truth(0), truth(1), spec_.motion.ground_z);
    d.height = truth(2) - spec_.motion.ground_z;
    d.target = landing_target_;
    d.vz = truth(5);
    touchdowns_.push_back(d);
  }
  motors_ = out.motors;
  if (!out.motors)
    ++motors_off_;
  else if (!out.from_controller)
    ++blind_;
  else
    ++outcomes_[static_cast<int>(out.tick.outcome)];
  char row[192];
  std::snprintf(row, sizeof row, "%.2f,%s,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f\n", t,
                flight::to_string(seg.mode), truth(0), truth(1), truth(2), ref.p(0), ref.p(1),
                ref.p(2), (truth.head<3>() - ref.p).norm());
  csv_ += row;
  for (Index i = 0; i < u.size(); ++i) fnv(digest_, u(i));
  for (Index i = 0; i < truth.size(); ++i) fnv(digest_, truth(i));
}

void MissionRecorder::finish(double t_end) {
  flight::EventAnswer a;
  while (mm_.poll_answer(a)) answer(a);
  segments_.back().end = t_end;
}

namespace {
struct Verdict {
  bool answered = false, accepted = true;
  const std::string* refusal = nullptr;
  const std::string* reason = nullptr;
};
}  // namespace

std::string MissionRecorder::json(const MissionOptions& o, const flight::Controller& c,
                                  const std::string& plant) const {
  JsonWriter w;
  w.begin_object();
  w.key("mission").value(spec_.file);
  w.key("title").value(spec_.title);
  w.key("config").value(spec_.config_file);
  w.key("plant").value(plant);
  w.key("controller").value(epc_ ? "epc" : "mpc");
  w.key("database");
  if (o.database.empty())
    w.null();
  else
    w.value(o.database);
  w.key("epc_driver")
      .value(!epc_                             ? "none"
             : o.driver == EpcDriver::kRuntime ? "runtime"
                                               : "compiler");
  w.key("duration").value(spec_.duration);
  w.key("seed").value(spec_.seed);

  bool entered[flight::kModeCount] = {};
  w.key("modes_entered").begin_array();
  for (const Segment& s : segments_)
    if (!entered[static_cast<int>(s.mode)]) {
      entered[static_cast<int>(s.mode)] = true;
      w.value(flight::to_string(s.mode));
    }
  w.end_array();
  w.key("modes").begin_array();
  for (std::size_t i = 0; i < segments_.size(); ++i) {
    const Segment& s = segments_[i];
    w.begin_object();
    w.key("mode").value(flight::to_string(s.mode));
    w.key("entered_at").value(s.start);
    w.key("left_at").value(s.end);
    w.key("cause").value(i == 0 ? "start" : flight::to_string(s.cause));
    w.key("event");
    if (s.event >= 0)
      w.value(s.event);
    else
      w.null();
    w.key("ticks").value(s.ticks);
    w.key("tracked_ticks").value(s.tracked);
    w.key("tracking_rms").value(s.tracked ? std::sqrt(s.sq / static_cast<double>(s.tracked)) : 0.0);
    w.key("tracking_max").value(s.max);
    w.end_object();
  }
  w.end_array();

  long accepted = 0, refused = 0, unexpected = 0;
  w.key("events").begin_array();
  for (std::size_t i = 0; i < spec_.events.size(); ++i) {
    const MissionEvent& e = spec_.events[i];
    Verdict v;
    for (const Answer& a : answers_[i]) {
      v.answered = true;
      if (!a.accepted && v.accepted) {
        v.accepted = false;
        v.refusal = &a.refusal;
        v.reason = &a.reason;
      }
    }
    const bool fault = e.posts.empty();
    const bool complete = answers_[i].size() == e.posts.size();
    if (!fault && complete) (v.accepted ? accepted : refused) += 1;
    const bool as_expected =
        e.expect.empty() || (complete && (e.expect == "accepted") == v.accepted && !fault);
    if (!as_expected) ++unexpected;
    w.begin_object();
    w.key("index").value(static_cast<long>(i));
    w.key("at").value(e.at);
    w.key("kind").value(e.kind);
    w.key("sent_at").value(sent_at_[i]);
    w.key("expect").value(e.expect);
    w.key("posts").value(static_cast<long>(e.posts.size()));
    w.key("answered").value(static_cast<long>(answers_[i].size()));
    w.key("accepted");
    if (fault || !complete)
      w.null();
    else
      w.value(v.accepted);
    w.key("refusal").value(v.refusal ? *v.refusal : std::string());
    w.key("reason").value(v.reason ? *v.reason : std::string());
    w.key("answered_at");
    if (answers_[i].empty())
      w.null();
    else
      w.value(answers_[i].back().time);
    w.key("as_expected").value(as_expected);
    w.end_object();
  }
  w.end_array();
  w.key("events_accepted").value(accepted);
  w.key("events_refused").value(refused);
  w.key("events_unexpected").value(unexpected);

  w.key("touchdowns").begin_array();
  const Touchdown* landing = nullptr;
  for (const Touchdown& d : touchdowns_) {
    if (!landing && d.mode == Mode::kLand) landing = &d;
    w.begin_object();
    w.key("time").value(d.time);
    w.key("mode").value(flight::to_string(d.mode));
    w.key("point");
    vec3(w, d.point);
    w.key("target");
    vec3(w, d.target);
    w.key("error").value((d.point - d.target).norm());
    w.key("vertical_speed").value(std::abs(d.vz));
    w.key("cutoff_height").value(d.height);
    w.end_object();
  }
  w.end_array();
  w.key("landing");
  if (landing) {
    w.begin_object();
    w.key("time").value(landing->time);
    w.key("error").value((landing->point - landing->target).norm());
    w.key("vertical_speed").value(std::abs(landing->vz));
    w.end_object();
  } else {
    w.null();
  }

  w.key("ticks").begin_object();
  w.key("total").value(ticks_);
  w.key("motors_off").value(motors_off_);
  w.key("blind").value(blind_);
  w.key(epc_ ? "database" : "solved").value(outcomes_[0]);
  w.key("fallback").value(outcomes_[1]);
  w.key("last_resort").value(outcomes_[2]);
  w.key("failed").value(outcomes_[3]);
  w.key("controller_ticks").value(c.counters().ticks);
  w.end_object();
  w.key("final_mode").value(flight::to_string(mm_.mode()));
  char hex[17];
  std::snprintf(hex, sizeof hex, "%016llx", static_cast<unsigned long long>(digest_));
  w.key("tick_digest").value(hex);
  w.end_object();
  return w.str() + "\n";
}

std::string MissionRecorder::summary() const {
  std::string s;
  char line[256];
  std::snprintf(line, sizeof line, "mission %s: %zu mode entries, final mode %s\n",
                spec_.title.empty() ? spec_.file.c_str() : spec_.title.c_str(), segments_.size(),
                flight::to_string(mm_.mode()));
  s += line;
  for (const Touchdown& d : touchdowns_) {
    std::snprintf(line, sizeof line,
                  "  touchdown (%s) at %.2f s: %.4f m from [%.3f %.3f %.3f], %.3f m/s down\n",
                  flight::to_string(d.mode), d.time, (d.point - d.target).norm(), d.target(0),
                  d.target(1), d.target(2), std::abs(d.vz));
    s += line;
  }
  std::snprintf(line, sizeof line,
                "  ticks %ld: motors off %ld, blind %ld, %s %ld, fallback %ld, last resort %ld, "
                "failed %ld\n",
                ticks_, motors_off_, blind_, epc_ ? "database" : "solved", outcomes_[0],
                outcomes_[1], outcomes_[2], outcomes_[3]);
  s += line;
  std::snprintf(line, sizeof line, "  tick digest %016llx\n",
                static_cast<unsigned long long>(digest_));
  s += line;
  return s;
}

}  // namespace epc::compiler
