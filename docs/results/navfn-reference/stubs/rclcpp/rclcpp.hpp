#pragma once
namespace rclcpp { inline int get_logger(const char *) { return 0; } }
#define RCLCPP_DEBUG(...) do {} while (0)
#define RCLCPP_WARN(...) do {} while (0)
#define RCLCPP_ERROR(...) do {} while (0)
#define RCLCPP_INFO(...) do {} while (0)
