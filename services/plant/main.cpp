// afm-plant: the instrument hardware (a simulated profile, or the replay of a recorded raster). It
// owns the sample clock (lockstep or paced real time) and runs a job's sequence (scan::RunSequence)
// or an injection experiment on PlantRun: X/Y from afm-scan's line plans, answers from the armed
// controller, the raster out as RecordBlocks. A lost controller or plan stream, or a stop (SIGTERM),
// ends the raster, retracts Z and fails the run with its fault (PlantRunStatus.fault, an IDL enum).
#include "plant_service.hpp"

namespace {

using afm_plant::kSvc;
using afm_plant::PlantService;

int Main(int argc, char** argv) {
  using namespace afm;
  ArgParser args(kSvc,
                 "[--mode lockstep|realtime] [--timeout-s S] [--silence-samples N] [--record-timeout-s S] [--data DIR] [--allow DIRS] "
                 "[--rt SPEC]");
  args.opt("rt", "off", "real-time options of the run thread: fifo=P (SCHED_FIFO, [1, 98]), cpu=C, mlock, comma-separated; or off");
  services::DeclareDataOptions(&args, "the data folder: experiments record only inside it ($AFM_DATA_DIR)");
  services::DeclareLinkOptions(&args);
  args.epilog(std::string(services::kServiceEnvironment) + services::kDataEnvironment);
  services::Service svc;
  if (int rc = services::Start(kSvc, argc, argv, &args, true, &svc); rc >= 0) return rc;
  const PathPolicy files = services::DataPolicyOf(args);
  transport::PlantLinkOptions lo;
  if (auto st = services::ReadLinkOptions(args, &lo); !st.ok()) return services::Refuse(kSvc, st.message(), 2);
  auto rt = RealtimeOptions::Parse(args.get("rt"), "--rt");
  if (!rt.ok()) return services::Refuse(kSvc, rt.message(), 2);
  PlantService plant(svc.node.get(), lo, &files);
  plant.set_realtime(*rt);
  if (auto st = plant.Init(); !st.ok()) return services::Refuse(kSvc, st.message());
  AFM_LOG(kSvc, "ready (instrument %s, DDS domain %d, default clock %s, real-time options %s)", svc.cfg.instrument.c_str(),
          svc.cfg.domain_id, lo.mode == transport::ClockMode::kLockstep ? "lockstep" : "realtime", rt->ToString().c_str());
  plant.Loop();
  AFM_LOG(kSvc, "stopped");
  return afm::services::ExitCode();
}

}  // namespace

int main(int argc, char** argv) { return Main(argc, argv); }
