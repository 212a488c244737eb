#pragma once

// What the tests ask of an error: that it is thrown, of the type the contract names, with a
// message that says what is wrong. Test-only.

#include <gtest/gtest.h>

#include <string>

#include "endoscale/core/errors.h"

namespace endoscale::testing {

// Runs `call`, which must throw an `Error` (InputError, or OptionError for a bad option) whose
// message contains `expected`. A test failure otherwise: no error, or a message without it. An
// error of another type is not caught, and fails the test as uncaught.
template <typename Error = InputError, typename Call>
void ExpectErrorNaming(Call&& call, const std::string& expected) {
  try {
    call();
    ADD_FAILURE() << "no error; expected one naming " << expected;
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(expected), std::string::npos) << e.what();
  }
}

}  // namespace endoscale::testing
