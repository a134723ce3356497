// The log line of a service or tool: "[<name>] <printf text>" on stdout, flushed at once (the
// supervisor sends each process's stdout to <state>/logs/<name>.log). Not for the real-time path.
#pragma once
#include <cstdio>

#define AFM_LOG(name, ...)      \
  do {                          \
    std::printf("[%s] ", name); \
    std::printf(__VA_ARGS__);   \
    std::printf("\n");          \
    std::fflush(stdout);        \
  } while (0)
