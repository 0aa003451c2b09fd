#include "actors/env/mjcf.h"

#include <cstdio>
#include <cstring>

namespace pianola::env {

Result<ModelPtr> compile_mjcf(const std::string& xml, const std::string& what) {
  // mjVFS is large (MuJoCo 2.2.2: 2000 file slots); keep it off the stack.
  auto vfs = std::make_unique<mjVFS>();
  mj_defaultVFS(vfs.get());
  const char* kFile = "pianola_model.xml";
  if (mj_makeEmptyFileVFS(vfs.get(), kFile, static_cast<int>(xml.size())) != 0) {
    return internal_error("compiling " + what + ": MuJoCo's virtual file system refused the model text");
  }
  const int index = mj_findFileVFS(vfs.get(), kFile);
  std::memcpy(vfs->filedata[index], xml.data(), xml.size());
  char error[1024] = "";
  mjModel* m = mj_loadXML(kFile, vfs.get(), error, sizeof error);
  mj_deleteVFS(vfs.get());
  if (m == nullptr) {
    return invalid_argument("MuJoCo rejected " + what + ": " + error +
                            " (check the hand/piano configuration that generated it)");
  }
  return ModelPtr(m);
}

std::string num(double v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

std::string vec3(double x, double y, double z) { return num(x) + " " + num(y) + " " + num(z); }

std::string vec4(double w, double x, double y, double z) { return vec3(w, x, y) + " " + num(z); }

std::string assemble_mjcf(const std::string& model_name, const std::string& header, const MjcfParts& parts) {
  std::string xml = "<mujoco model=\"" + model_name + "\">\n";
  xml += "<compiler autolimits=\"true\" angle=\"radian\"/>\n";
  xml += header;
  auto section = [&xml](const char* tag, const std::string& body) {
    if (body.empty()) return;
    xml += "<";
    xml += tag;
    xml += ">\n" + body + "</";
    xml += tag;
    xml += ">\n";
  };
  section("default", parts.defaults);
  section("asset", parts.assets);
  section("worldbody", parts.worldbody);
  section("contact", parts.contact);
  section("tendon", parts.tendons);
  section("actuator", parts.actuators);
  section("sensor", parts.sensors);
  xml += "</mujoco>\n";
  return xml;
}

}  // namespace pianola::env
