#pragma once
#include <stdexcept>
namespace nav2_core { struct PlannerCancelled : std::runtime_error { using std::runtime_error::runtime_error; }; }
