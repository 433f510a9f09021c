// Engine::DeleteActor on the engine itself (no gRPC), for the paths a client cannot line up:
// a refusal (an open publisher, a state file that cannot be removed) changes nothing; a
// subscriber that attaches to the actor after the deletion is ended at once; an import or a
// reset through a handle taken before the deletion, or a calibration session opened on it, is
// refused instead of resurrecting the actor's state file; the name then makes a new,
// uncalibrated actor. And a take holds one skeleton: while one records, no calibration path
// (apply, import, reset) changes the actor's body or its state file.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <future>
#include <string>

#include "posecast/server/calibration_sessions.h"
#include "posecast/server/engine.h"
#include "posecast/server/takes.h"
#include "posecast/synth/calibration_file.h"
#include "posecast/synth/skeleton_model.h"
#include "tests/server/calibration_test_util.h"
#include "tests/server/server_test_util.h"

namespace posecast::testing {
namespace {

using server::Actor;
using server::Engine;
using server::PoseSink;
using server::SolvedFrame;
using ::testing::HasSubstr;
using ::testing::StartsWith;

// Records how it was drained.
class RecordingSink : public PoseSink {
 public:
  void Offer(const std::shared_ptr<const SolvedFrame>&) override {}
  void Drain(const absl::Status& status) override {
    ++drains;
    last = status;
  }
  bool wants_globals() const override { return false; }
  int drains = 0;
  absl::Status last;
};

// A skeleton model and an offline calibration of `actor` in `dir`, and the options of an engine
// with a state directory there.
server::EngineOptions CalibratedSetup(const TempDir& dir, const std::string& actor, int seed,
                                      absl::StatusOr<OfflineCalibration>* made) {
  EXPECT_TRUE(SaveProceduralSkeletonModel(dir.File("model.skm")).ok());
  absl::StatusOr<synth::SkeletonModel> model = synth::SkeletonModel::Load(dir.File("model.skm"));
  EXPECT_TRUE(model.ok()) << model.status();
  *made = model.ok() ? CalibrateOffline(*model, actor, seed) : model.status();
  EXPECT_TRUE(made->ok()) << made->status();
  server::EngineOptions options;
  options.workers = 1;
  options.state_dir = dir.File("state");
  options.skeleton_model_path = dir.File("model.skm");
  return options;
}

// An engine with a state directory whose actor "ann" is calibrated (its state file written).
class CalibratedEngineTest : public ::testing::Test {
 protected:
  void SetUp() override {
    options_ = CalibratedSetup(dir_, "ann", 3, &made_);
    ASSERT_TRUE(made_.ok());
    engine_ = std::make_unique<Engine>(options_, &metrics_);
    ASSERT_TRUE(engine_->Load("").ok());
    absl::StatusOr<std::shared_ptr<Actor>> ann = engine_->GetOrCreateActor("ann");
    ASSERT_TRUE(ann.ok()) << ann.status();
    ann_ = *ann;
    ASSERT_TRUE(engine_->ImportCalibration(*ann_, made_->text).ok());
    ASSERT_TRUE(std::filesystem::exists(file_));
  }
  void TearDown() override {
    if (engine_) engine_->Stop();
  }

  TempDir dir_;
  absl::StatusOr<OfflineCalibration> made_;
  server::EngineOptions options_;
  server::ServiceMetrics metrics_;
  std::unique_ptr<Engine> engine_;
  std::shared_ptr<Actor> ann_;
  const std::string file_ = dir_.File("state") + "/calibrations/ann.json";
};

TEST_F(CalibratedEngineTest, ARefusedDeletionChangesNothingAndAStaleHandleCannotResurrectIt) {
  ASSERT_TRUE(std::filesystem::exists(file_));

  // An open publisher: refused.
  ann_->AddPublisher(1);
  absl::StatusOr<Engine::Deleted> deleted = engine_->DeleteActor("ann");
  EXPECT_EQ(deleted.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(std::string(deleted.status().message()), HasSubstr("has 1 Publish stream(s) open"));
  ann_->AddPublisher(-1);
  EXPECT_EQ(engine_->FindActor("ann"), ann_);
  EXPECT_TRUE(std::filesystem::exists(file_));

  // The state file cannot be removed (a non-empty folder in its place): refused, still there.
  const std::string text = ReadFile(file_);
  std::filesystem::remove(file_);
  std::filesystem::create_directories(file_ + "/in-the-way");
  deleted = engine_->DeleteActor("ann");
  EXPECT_FALSE(deleted.ok());
  EXPECT_THAT(std::string(deleted.status().message()), StartsWith("actor 'ann' not deleted: "));
  EXPECT_EQ(engine_->FindActor("ann"), ann_);
  EXPECT_NE(ann_->body(), nullptr);
  EXPECT_EQ(metrics_.actors.value(), 1);
  std::filesystem::remove_all(file_);
  WriteFile(file_, text);

  // Deleted: the subscriber attached before is drained with the reason, and so is one that
  // attaches through the old handle afterwards.
  RecordingSink before, after;
  ann_->AddSubscriber(&before);
  deleted = engine_->DeleteActor("ann");
  ASSERT_TRUE(deleted.ok()) << deleted.status();
  EXPECT_TRUE(deleted->was_calibrated);
  EXPECT_EQ(deleted->subscribers_ended, 1);
  EXPECT_EQ(deleted->calibration_json, text);
  EXPECT_EQ(before.drains, 1);
  EXPECT_EQ(before.last, absl::NotFoundError("actor 'ann' was deleted"));
  ann_->AddSubscriber(&after);
  EXPECT_EQ(after.drains, 1);
  EXPECT_EQ(after.last, absl::NotFoundError("actor 'ann' was deleted"));
  ann_->RemoveSubscriber(&before);
  ann_->RemoveSubscriber(&after);
  EXPECT_EQ(engine_->FindActor("ann"), nullptr);
  EXPECT_FALSE(std::filesystem::exists(file_));
  EXPECT_EQ(metrics_.actors.value(), 0);
  const std::shared_ptr<const server::ActorBody> made_body = ann_->body();

  // The old handle can neither be calibrated nor reset: no state file comes back.
  absl::StatusOr<Engine::Imported> imported = engine_->ImportCalibration(*ann_, made_->text);
  EXPECT_EQ(imported.status(), absl::NotFoundError("actor 'ann' was deleted"));
  EXPECT_EQ(engine_->ResetCalibration(*ann_).status(),
            absl::NotFoundError("actor 'ann' was deleted"));
  EXPECT_FALSE(std::filesystem::exists(file_));
  // Nor can a calibration session opened on it as it was being deleted apply its result.
  {
    server::CalibrationSessions sessions(engine_.get());
    absl::StatusOr<server::CalibrationSessions::Started> started = sessions.Start(ann_);
    ASSERT_TRUE(started.ok()) << started.status();
    std::promise<absl::Status> finished;
    sessions.Finish(started->session_id, /*apply=*/true,
                    [&](absl::StatusOr<server::FinishOutcome> outcome) {
                      finished.set_value(outcome.status());
                    });
    EXPECT_EQ(
        finished.get_future().get(),
        absl::FailedPreconditionError("actor 'ann' was deleted; the calibration is not applied"));
  }
  EXPECT_EQ(ann_->body(), made_body);
  EXPECT_FALSE(std::filesystem::exists(file_));

  // The name makes a new actor, uncalibrated, which the old handle is not.
  absl::StatusOr<std::shared_ptr<Actor>> again = engine_->GetOrCreateActor("ann");
  ASSERT_TRUE(again.ok());
  EXPECT_NE(*again, ann_);
  EXPECT_EQ((*again)->body(), nullptr);
  EXPECT_EQ(engine_->ImportCalibration(*ann_, made_->text).status().code(),
            absl::StatusCode::kNotFound);
  EXPECT_EQ((*again)->body(), nullptr);
}

TEST_F(CalibratedEngineTest, NoCalibrationChangesTheBodyOfAnActorBeingRecorded) {
  const std::string text = ReadFile(file_);
  const std::shared_ptr<const server::ActorBody> body = ann_->body();
  absl::StatusOr<std::unique_ptr<server::TakeStore>> takes =
      server::TakeStore::Open(dir_.File("takes"));
  ASSERT_TRUE(takes.ok()) << takes.status();
  absl::StatusOr<server::TakeInfo> started = (*takes)->Start(ann_, engine_->skeleton(), "t1");
  ASSERT_TRUE(started.ok()) << started.status();
  EXPECT_TRUE(started->calibrated);
  EXPECT_EQ(ReadFile(dir_.File("takes") + "/t1/calibration.json"), body->file_text);

  const absl::Status refused = absl::FailedPreconditionError(
      "actor 'ann' is being recorded (take 't1'); stop the take before changing its calibration");
  EXPECT_EQ(engine_->ImportCalibration(*ann_, made_->text).status(), refused);
  EXPECT_EQ(engine_->ResetCalibration(*ann_).status(), refused);
  {
    server::CalibrationSessions sessions(engine_.get());
    absl::StatusOr<server::CalibrationSessions::Started> session = sessions.Start(ann_);
    ASSERT_TRUE(session.ok()) << session.status();
    const auto finish = [&] {
      std::promise<absl::Status> finished;
      sessions.Finish(session->session_id, /*apply=*/true,
                      [&](absl::StatusOr<server::FinishOutcome> outcome) {
                        finished.set_value(outcome.status());
                      });
      return finished.get_future().get();
    };
    const absl::Status finished = finish();
    EXPECT_EQ(finished.code(), absl::StatusCode::kFailedPrecondition);
    EXPECT_THAT(std::string(finished.message()),
                HasSubstr("is being recorded (take 't1'); stop the take before changing its "
                          "calibration (the session stays open: finish it again then)"));
    // The session is still there: after the take it is solved (and refused for its missing
    // poses, none having been captured).
    ASSERT_TRUE((*takes)->Stop("t1").ok());
    const absl::Status again = finish();
    EXPECT_NE(again.code(), absl::StatusCode::kNotFound) << again;
    EXPECT_THAT(std::string(again.message()), ::testing::Not(HasSubstr("being recorded")));
  }
  EXPECT_EQ(ann_->body(), body);
  EXPECT_EQ(ReadFile(file_), text);
  // The take has ended: the calibration may change again.
  absl::StatusOr<bool> reset = engine_->ResetCalibration(*ann_);
  ASSERT_TRUE(reset.ok()) << reset.status();
  EXPECT_TRUE(*reset);
  EXPECT_FALSE(std::filesystem::exists(file_));
}

// A Publish stream that opens while the deletion removes the state file keeps the actor: the
// deletion is refused and the file is put back as it was, so nothing changed.
TEST(EngineDeleteTest, APublisherArrivingDuringTheDeletionKeepsTheActorAndItsFile) {
  TempDir dir;
  absl::StatusOr<OfflineCalibration> made;
  server::EngineOptions options = CalibratedSetup(dir, "bea", 4, &made);
  ASSERT_TRUE(made.ok());
  server::ServiceMetrics metrics;
  const std::string file = dir.File("state") + "/calibrations/bea.json";
  std::shared_ptr<Actor> bea;
  int removals = 0;
  bool file_gone_in_window = false;
  options.after_state_file_removed_for_testing = [&](const std::string& actor) {
    ++removals;
    EXPECT_EQ(actor, "bea");
    file_gone_in_window = !std::filesystem::exists(file);
    if (removals == 1) bea->AddPublisher(1);  // the agent connects just now
  };
  Engine engine(options, &metrics);
  ASSERT_TRUE(engine.Load("").ok());
  absl::StatusOr<std::shared_ptr<Actor>> created = engine.GetOrCreateActor("bea");
  ASSERT_TRUE(created.ok());
  bea = *created;
  ASSERT_TRUE(engine.ImportCalibration(*bea, made->text).ok());
  const std::string text = ReadFile(file);
  const std::shared_ptr<const server::ActorBody> body = bea->body();

  absl::StatusOr<Engine::Deleted> deleted = engine.DeleteActor("bea");
  EXPECT_EQ(removals, 1);
  EXPECT_TRUE(file_gone_in_window);
  EXPECT_EQ(deleted.status(),
            absl::FailedPreconditionError("actor 'bea' has 1 Publish stream(s) open; stop its "
                                          "sensor agent first (its next frame would create the "
                                          "actor again)"));
  EXPECT_EQ(engine.FindActor("bea"), bea);
  EXPECT_EQ(bea->body(), body);
  ASSERT_TRUE(std::filesystem::exists(file));
  EXPECT_EQ(ReadFile(file), text);  // put back byte for byte
  EXPECT_EQ(metrics.actors.value(), 1);
  EXPECT_EQ(metrics.calibration_state_errors.value(), 0);

  // Once the stream has gone, the deletion goes through.
  bea->AddPublisher(-1);
  deleted = engine.DeleteActor("bea");
  ASSERT_TRUE(deleted.ok()) << deleted.status();
  EXPECT_EQ(removals, 2);
  EXPECT_EQ(deleted->calibration_json, text);
  EXPECT_FALSE(std::filesystem::exists(file));
  EXPECT_EQ(engine.FindActor("bea"), nullptr);
  engine.Stop();
}

}  // namespace
}  // namespace posecast::testing
