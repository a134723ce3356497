// The plant the control tests analyse: the modal transfer function of profiles/thesis-rig.json
// (PSD volts per control volt), read from the profile so that the tests follow it.
#pragma once
#include <gtest/gtest.h>

#include <string>

#include "afm/core/json.hpp"
#include "afm/signal/lti.hpp"

inline afm::signal::ModalTf ThesisRig() {
  auto doc = afm::ReadJsonFile(std::string(AFM_SOURCE_DIR) + "/profiles/thesis-rig.json");
  EXPECT_TRUE(doc.ok()) << doc.message();
  auto g = afm::signal::ModalTf::FromJson((*doc)["modal"]["transfer_function"], "tf");
  EXPECT_TRUE(g.ok()) << g.message();
  return g.value();
}
