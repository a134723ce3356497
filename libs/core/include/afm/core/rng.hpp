// Seeded random streams. Each component draws from its own stream, derived from the job seed and
// a component name, so adding noise to one component never changes another's realisation and a
// job is reproducible bit for bit for a given seed. xoshiro256++ (Blackman & Vigna), seeded by
// splitmix64; normal deviates by the polar Box-Muller method. No allocation, no exceptions.
#pragma once
#include <cmath>
#include <cstdint>
#include <string_view>

namespace afm {

class Rng {
 public:
  Rng() : Rng(0) {}
  explicit Rng(uint64_t seed) { Seed(seed); }
  // Stream for component `name` of a job with seed `seed`.
  Rng(uint64_t seed, std::string_view name) { Seed(seed ^ Hash(name)); }

  void Seed(uint64_t seed) {
    uint64_t x = seed;
    for (auto& si : s_) si = SplitMix(x);
    have_spare_ = false;
  }
  uint64_t NextU64() {
    const uint64_t result = Rotl(s_[0] + s_[3], 23) + s_[0];
    const uint64_t t = s_[1] << 17;
    s_[2] ^= s_[0];
    s_[3] ^= s_[1];
    s_[1] ^= s_[2];
    s_[0] ^= s_[3];
    s_[2] ^= t;
    s_[3] = Rotl(s_[3], 45);
    return result;
  }
  // Uniform in [0, 1).
  double Uniform() { return static_cast<double>(NextU64() >> 11) * 0x1.0p-53; }
  // Standard normal.
  double Normal() {
    if (have_spare_) {
      have_spare_ = false;
      return spare_;
    }
    double u, v, s;
    do {
      u = 2.0 * Uniform() - 1.0;
      v = 2.0 * Uniform() - 1.0;
      s = u * u + v * v;
    } while (s >= 1.0 || s == 0.0);
    const double f = std::sqrt(-2.0 * std::log(s) / s);
    spare_ = v * f;
    have_spare_ = true;
    return u * f;
  }

  static constexpr uint64_t Hash(std::string_view s) {  // FNV-1a 64
    uint64_t h = 1469598103934665603ull;
    for (char c : s) {
      h ^= static_cast<unsigned char>(c);
      h *= 1099511628211ull;
    }
    return h;
  }

 private:
  static uint64_t Rotl(uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
  static uint64_t SplitMix(uint64_t& x) {
    uint64_t z = (x += 0x9e3779b97f4a7c15ull);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
  }
  uint64_t s_[4]{};
  double spare_ = 0.0;
  bool have_spare_ = false;
};

}  // namespace afm
