#pragma once
// Opens the camera and projector a rig file names: the virtual rig of rig-sim, an Aravis
// camera, a projector window or none. What cam-bracket calls, so a recipe switches between
// simulation and hardware by its rig file alone.

#include <cstdint>
#include <memory>

#include "acquire/aravis_camera.h"
#include "acquire/device.h"
#include "sim/rig.h"
#include "sim/virtual_rig.h"

namespace tl::acquire {

struct RigDevices {
  std::shared_ptr<Camera> camera;
  std::shared_ptr<Projector> projector;
  std::shared_ptr<sim::VirtualRig> virtual_rig;  // set when the camera is the virtual one
};

// `seed` seeds the virtual rig's noise; `aravis` applies to an Aravis camera only. A virtual
// camera needs the virtual projector (it renders what that projector shows) and the reverse.
// Throws tl::Error naming the rig file's field for anything else.
RigDevices open_rig_devices(const sim::RigOptions& rig, std::uint64_t seed,
                            const AravisOptions& aravis = {});

}  // namespace tl::acquire
