// Pieces of an MJCF document, so the piano and each hand can be generated separately and the scene
// assembled in one place (actors/env/scene.cpp). Every string holds complete XML elements.
#pragma once

#include <memory>
#include <string>

#include <mujoco/mujoco.h>

#include "common/status.h"

namespace pianola::env {

struct MjcfParts {
  std::string defaults;   // children of <default> (e.g. <default class="rh_plastic">...</default>)
  std::string assets;     // children of <asset> (materials)
  std::string worldbody;  // children of <worldbody>
  std::string contact;    // children of <contact> (<exclude .../>)
  std::string tendons;    // children of <tendon>
  std::string actuators;  // children of <actuator>
  std::string sensors;    // children of <sensor>

  MjcfParts& operator+=(const MjcfParts& o) {
    defaults += o.defaults, assets += o.assets, worldbody += o.worldbody, contact += o.contact;
    tendons += o.tendons, actuators += o.actuators, sensors += o.sensors;
    return *this;
  }
};

// A complete <mujoco> document from parts. `header` holds elements placed before <default>
// (<compiler>, <option>, <size>); the result always sets autolimits (MuJoCo 2.2.2 needs it).
std::string assemble_mjcf(const std::string& model_name, const std::string& header, const MjcfParts& parts);

struct ModelDeleter {
  void operator()(mjModel* m) const { mj_deleteModel(m); }
};
struct DataDeleter {
  void operator()(mjData* d) const { mj_deleteData(d); }
};
using ModelPtr = std::unique_ptr<mjModel, ModelDeleter>;
using DataPtr = std::unique_ptr<mjData, DataDeleter>;

// Compiles an MJCF document held in memory (through MuJoCo's virtual file system, no disk).
// `what` names the model in the error, which quotes MuJoCo's own message.
Result<ModelPtr> compile_mjcf(const std::string& xml, const std::string& what);

// "1.5 -0.25 0" with enough digits to round-trip a double.
std::string vec3(double x, double y, double z);
std::string vec4(double w, double x, double y, double z);
std::string num(double v);

}  // namespace pianola::env
