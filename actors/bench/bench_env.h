// pianola bench env: piano env control steps/s on one core, against raw MuJoCo stepping.
#pragma once

namespace pianola {

int bench_env_main(int argc, char** argv);  // bench_env.cpp

}  // namespace pianola
