#include "study/plot.h"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>

namespace mixture::study {
namespace {

std::string ErrnoText() { return std::strerror(errno); }

// A number for a data block ("NaN" is a gap for gnuplot).
std::string DataNumber(double v) {
  if (!std::isfinite(v)) return "NaN";
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.10g", v);
  return buf;
}

// The child: stdin / stdout / stderr from the pipes, then exec; 127 when exec fails.
[[noreturn]] void ExecChild(const std::vector<std::string>& argv, int in, int out, int err) {
  ::dup2(in, STDIN_FILENO);
  ::dup2(out, STDOUT_FILENO);
  ::dup2(err, STDERR_FILENO);
  std::vector<char*> args;
  for (const auto& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  ::execvp(args[0], args.data());
  ::_exit(127);
}

// Writes `input` to `in_fd` and collects both outputs until the child closes them; polling
// all three keeps a chatty child from blocking on a full pipe while we still write.
void Pump(int in_fd, int out_fd, int err_fd, const std::string& input, std::string* out,
          std::string* err) {
  size_t written = 0;
  if (input.empty()) ::close(in_fd), in_fd = -1;
  // Non-blocking, so that a write never waits for more room than poll promised.
  if (in_fd >= 0) ::fcntl(in_fd, F_SETFL, ::fcntl(in_fd, F_GETFL) | O_NONBLOCK);
  char buf[65536];
  while (out_fd >= 0 || err_fd >= 0) {
    pollfd fds[3] = {{out_fd, POLLIN, 0}, {err_fd, POLLIN, 0}, {in_fd, POLLOUT, 0}};
    if (::poll(fds, in_fd >= 0 ? 3 : 2, -1) < 0) {
      if (errno == EINTR) continue;
      break;
    }
    for (int k = 0; k < 2; ++k) {
      int& fd = k == 0 ? out_fd : err_fd;
      if (fd < 0 || !(fds[k].revents & (POLLIN | POLLHUP | POLLERR))) continue;
      const ssize_t n = ::read(fd, buf, sizeof(buf));
      if (n > 0) {
        (k == 0 ? out : err)->append(buf, n);
      } else if (n == 0 || errno != EINTR) {
        ::close(fd);
        fd = -1;
      }
    }
    if (in_fd >= 0 && fds[2].revents) {
      bool finished = !(fds[2].revents & POLLOUT);  // the reader has gone
      if (!finished) {
        const ssize_t n = ::write(in_fd, input.data() + written, input.size() - written);
        if (n > 0) written += n;
        finished = written == input.size() || (n < 0 && errno != EINTR && errno != EAGAIN);
      }
      if (finished) ::close(in_fd), in_fd = -1;
    }
  }
  if (in_fd >= 0) ::close(in_fd);
}

std::string LastLine(std::string s) {
  while (!s.empty() && (s.back() == '\n' || s.back() == '\r')) s.pop_back();
  const size_t nl = s.rfind('\n');
  return nl == std::string::npos ? s : s.substr(nl + 1);
}

}  // namespace

StatusOr<std::string> RunProgram(const std::vector<std::string>& argv, const std::string& input) {
  if (argv.empty() || argv[0].empty()) return InvalidArgumentError("no program to run");
  int in[2], out[2], err[2];
  if (::pipe(in) != 0) return InternalError("pipe: " + ErrnoText());
  if (::pipe(out) != 0 || ::pipe(err) != 0) return InternalError("pipe: " + ErrnoText());
  // A child that exits before reading its whole stdin must not kill us with SIGPIPE.
  struct sigaction ignore = {}, old = {};
  ignore.sa_handler = SIG_IGN;
  ::sigaction(SIGPIPE, &ignore, &old);
  const pid_t pid = ::fork();
  if (pid < 0) {
    ::sigaction(SIGPIPE, &old, nullptr);
    return InternalError("fork: " + ErrnoText());
  }
  if (pid == 0) {
    ::sigaction(SIGPIPE, &old, nullptr);
    ::close(in[1]), ::close(out[0]), ::close(err[0]);
    ExecChild(argv, in[0], out[1], err[1]);
  }
  ::close(in[0]), ::close(out[1]), ::close(err[1]);
  std::string stdout_text, stderr_text;
  Pump(in[1], out[0], err[0], input, &stdout_text, &stderr_text);
  int wstatus = 0;
  while (::waitpid(pid, &wstatus, 0) < 0 && errno == EINTR) {
  }
  ::sigaction(SIGPIPE, &old, nullptr);
  if (WIFEXITED(wstatus) && WEXITSTATUS(wstatus) == 127 && stdout_text.empty()) {
    return NotFoundError(argv[0] + ": cannot run (not installed or not in PATH)");
  }
  if (!WIFEXITED(wstatus) || WEXITSTATUS(wstatus) != 0) {
    return InternalError(argv[0] + " failed (status " + std::to_string(wstatus) +
                         "): " + LastLine(stderr_text));
  }
  return stdout_text;
}

std::string GnuplotString(const std::string& s) {
  std::string out = "'";
  for (char c : s) {
    if (c == '\'') {
      out += "''";  // the only escape of a single-quoted gnuplot string
    } else if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f) {
      out += ' ';  // a newline would end the command
    } else {
      out += c;
    }
  }
  return out + "'";
}

std::string BarChartScript(const std::vector<BarPanel>& panels, int width, int height) {
  std::string s;
  s += "set terminal pngcairo noenhanced size " + std::to_string(width) + "," +
       std::to_string(height) + " font 'Sans,10'\n";
  s += "set style data histogram\nset style histogram errorbars gap 1 lw 1\n";
  s += "set style fill solid 0.75 border -1\nset boxwidth 0.9\nset grid ytics\n";
  s += "set key below\nset xtics nomirror\n";
  s += "set multiplot layout 1," + std::to_string(panels.size()) + "\n";
  for (size_t p = 0; p < panels.size(); ++p) {
    const BarPanel& panel = panels[p];
    // Data block: one row per category, "label" mean err per series. Labels are read with
    // xtic(1) from column 1; quoted with double quotes, so those are replaced.
    const std::string block = "$panel" + std::to_string(p);
    s += block + " << EOD\n";
    for (size_t c = 0; c < panel.categories.size(); ++c) {
      std::string label;
      for (char ch : panel.categories[c]) {
        label += (ch == '"' || ch == '\\' || static_cast<unsigned char>(ch) < 0x20) ? '_' : ch;
      }
      s += "\"" + label + "\"";
      for (const BarSeries& series : panel.series) {
        const double mean = c < series.mean.size() ? series.mean[c] : NAN;
        const double err = c < series.err.size() && std::isfinite(series.err[c]) ? series.err[c] : 0.0;
        double lo = mean - err, hi = mean + err;  // the whisker, clipped to the scale
        if (std::isfinite(panel.ymin)) lo = std::max(lo, panel.ymin);
        if (std::isfinite(panel.ymax)) hi = std::min(hi, panel.ymax);
        s += " " + DataNumber(mean) + " " + DataNumber(lo) + " " + DataNumber(hi);
      }
      s += "\n";
    }
    s += "EOD\n";
    s += "set title " + GnuplotString(panel.title) + "\n";
    s += "set ylabel " + GnuplotString(panel.ylabel) + "\n";
    // Bars rise from 0; the axis starts there unless a bar or whisker goes below.
    bool negative = false;
    for (const BarSeries& series : panel.series) {
      for (size_t c = 0; c < series.mean.size(); ++c) {
        const bool has_err = c < series.err.size() && std::isfinite(series.err[c]);
        negative |= series.mean[c] - (has_err ? series.err[c] : 0.0) < 0;
      }
    }
    const std::string lo = std::isfinite(panel.ymin) ? DataNumber(panel.ymin) : negative ? "*" : "0";
    const std::string hi = std::isfinite(panel.ymax) ? DataNumber(panel.ymax) : "*";
    s += "set yrange [" + lo + ":" + hi + "]\n";
    s += "plot ";
    for (size_t k = 0; k < panel.series.size(); ++k) {
      if (k > 0) s += ", ";
      s += block + " using " + std::to_string(2 + 3 * k) + ":" + std::to_string(3 + 3 * k) + ":" +
           std::to_string(4 + 3 * k) +
           (k == 0 ? ":xtic(1)" : "") + " title " + GnuplotString(panel.series[k].name);
    }
    s += "\n";
  }
  s += "unset multiplot\n";
  return s;
}

StatusOr<std::string> RenderBarChart(const std::string& gnuplot,
                                     const std::vector<BarPanel>& panels, int width, int height) {
  ASSIGN_OR_RETURN(std::string png,
                   RunProgram({gnuplot}, BarChartScript(panels, width, height)));
  if (png.size() < 8 || png.compare(1, 3, "PNG") != 0) {
    return InternalError(gnuplot + " wrote no PNG (" + std::to_string(png.size()) + " bytes)");
  }
  return png;
}

}  // namespace mixture::study
