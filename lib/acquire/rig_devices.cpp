#include "acquire/rig_devices.h"

#include "acquire/projectors.h"
#include "util/error.h"

namespace tl::acquire {

RigDevices open_rig_devices(const sim::RigOptions& rig, std::uint64_t seed,
                            const AravisOptions& aravis) {
  const bool virtual_camera = rig.camera.kind == sim::CameraKind::kVirtual;
  const bool virtual_projector = rig.projector.kind == sim::ProjectorKind::kVirtual;
  if (virtual_camera != virtual_projector)
    throw Error(std::string("the rig pairs a ") + sim::kind_name(rig.camera.kind) +
                    " camera with a " + sim::kind_name(rig.projector.kind) + " projector",
                "the virtual camera only sees the virtual projector: make both virtual, or "
                "neither");
  RigDevices d;
  if (virtual_camera) {
    sim::VirtualDevices v = sim::make_virtual_devices(rig, seed);
    d.camera = v.camera;
    d.projector = v.projector;
    d.virtual_rig = v.rig;
    return d;
  }
  d.camera = std::make_shared<AravisCamera>(rig.camera.device, aravis);
  if (rig.projector.kind == sim::ProjectorKind::kWindow) {
    WindowProjectorOptions w;
    w.display = rig.projector.display;
    w.resolution = rig.projector.resolution;
    w.refresh_hz = rig.projector.refresh_hz;
    d.projector = std::make_shared<WindowProjector>(w);
  } else {
    d.projector = std::make_shared<NoProjector>(rig.projector.refresh_hz, rig.projector.resolution);
  }
  return d;
}

}  // namespace tl::acquire
