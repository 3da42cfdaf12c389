// Test helper process: republishes every sample of every topic received in partition
// "mixture.<run>" into "mixture.<run>.echo", for --seconds seconds.
#include <cstdio>
#include <cstdlib>
#include <string>

#include "common/dds/dds.h"

using namespace mixture;

template <typename T>
struct Pipe {
  dds::Reader<T> in;
  dds::Writer<T> out;
  int Pump() {
    auto n = in.Take(64, [&](const T& s, const dds::SampleInfo& info) {
      if (info.valid_data) (void)out.Write(s);
    });
    return n.ok() ? *n : 0;
  }
};

template <typename T>
Pipe<T> MakePipe(const dds::Participant& a, const dds::Participant& b) {
  return Pipe<T>{std::move(*dds::Reader<T>::Create(a)), std::move(*dds::Writer<T>::Create(b))};
}

int main(int argc, char** argv) {
  if (argc < 3) {
    std::fprintf(stderr, "usage: dds_echo RUN_ID SECONDS\n");
    return 2;
  }
  auto a = dds::Participant::Create(-1, dds::RunPartition(argv[1]));
  auto b = dds::Participant::Create(-1, dds::RunPartition(std::string(argv[1]) + ".echo"));
  if (!a.ok() || !b.ok()) {
    std::fprintf(stderr, "dds_echo: %s\n", (a.ok() ? b.status() : a.status()).ToString().c_str());
    return 1;
  }
  auto p1 = MakePipe<mixture_msg_Trajectory>(**a, **b);
  auto p2 = MakePipe<mixture_msg_PolicyWeights>(**a, **b);
  auto p3 = MakePipe<mixture_msg_SampleRequest>(**a, **b);
  auto p4 = MakePipe<mixture_msg_SampleBatch>(**a, **b);
  auto p5 = MakePipe<mixture_msg_Demonstration>(**a, **b);
  auto p6 = MakePipe<mixture_msg_Metrics>(**a, **b);
  auto p7 = MakePipe<mixture_msg_Control>(**a, **b);
  std::printf("ready\n");
  std::fflush(stdout);
  const dds_time_t end = dds_time() + DDS_SECS(std::atoi(argv[2]));
  while (dds_time() < end) {
    const int n = p1.Pump() + p2.Pump() + p3.Pump() + p4.Pump() + p5.Pump() + p6.Pump() + p7.Pump();
    if (n == 0) dds_sleepfor(DDS_MSECS(2));
  }
  return 0;
}
