// SPDX-License-Identifier: MIT
#include "earshot/capture/file_source.hpp"

#include <fcntl.h>
#include <poll.h>
#include <sndfile.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <system_error>
#include <thread>
#include <utility>
#include <vector>

#include "earshot/capture/hop_framer.hpp"
#include "earshot/capture/resampler.hpp"
#include "earshot/core/error.hpp"

namespace earshot {

namespace {

// A named pipe is read through a pipe of our own, fed by a thread that waits for the writer and for data with
// poll() and watches the stop flag: SIGINT/SIGTERM then end the run even when no writer ever came (open() of a
// FIFO blocks until one does) or a writer stalls (libsndfile's read() blocks and retries on EINTR). On stop, or
// when the writer closes, the thread closes its end, and libsndfile sees the end of the stream.
class fifo_pump {
 public:
  fifo_pump(const std::string& path, const std::atomic<bool>* stop) : stop_(stop) {
    fifo_ = ::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC);  // never blocks, writer or not
    if (fifo_ < 0) throw std::system_error(errno, std::generic_category());
    int ends[2];
    if (::pipe2(ends, O_CLOEXEC) != 0) {
      const int e = errno;
      ::close(fifo_);
      throw std::system_error(e, std::generic_category());
    }
    read_end_ = ends[0];
    write_end_ = ends[1];
    ::fcntl(write_end_, F_SETFL, O_NONBLOCK);
    thread_ = std::thread([this] { pump(); });
  }
  ~fifo_pump() {
    closing_.store(true);
    thread_.join();
    if (read_end_ >= 0) ::close(read_end_);
  }
  fifo_pump(const fifo_pump&) = delete;
  fifo_pump& operator=(const fifo_pump&) = delete;

  /// The end libsndfile reads; the caller owns it from now on.
  int release_read_end() noexcept { return std::exchange(read_end_, -1); }
  /// Whether the stop flag ended the stream (rather than the writer).
  bool stopped() const noexcept { return stopped_.load(); }

 private:
  bool quit() {
    if (stop_ != nullptr && stop_->load()) stopped_.store(true);
    return stopped_.load() || closing_.load();
  }
  // Waits up to 100 ms for `events` on fd; false when it is time to quit.
  bool wait(int fd, short events) {
    pollfd p{fd, events, 0};
    while (!quit()) {
      const int n = ::poll(&p, 1, 100);
      if (n > 0) return true;
      if (n < 0 && errno != EINTR) return false;
    }
    return false;
  }
  // Writes all of buf[0..n) to our pipe; false when the reader is gone or it is time to quit.
  bool forward(const char* buf, ssize_t n) {
    for (ssize_t done = 0; done < n;) {
      const ssize_t w = ::write(write_end_, buf + done, static_cast<std::size_t>(n - done));
      if (w > 0)
        done += w;
      else if (w < 0 && errno != EAGAIN && errno != EINTR)
        return false;
      else if (!wait(write_end_, POLLOUT))
        return false;
    }
    return true;
  }
  void pump() {
    std::vector<char> buf(1 << 16);
    while (wait(fifo_, POLLIN)) {
      const ssize_t n = ::read(fifo_, buf.data(), buf.size());
      if (n == 0) break;  // the writer closed
      if (n < 0 && (errno == EAGAIN || errno == EINTR)) continue;
      if (n < 0 || !forward(buf.data(), n)) break;
    }
    ::close(write_end_);
    ::close(fifo_);
  }

  const std::atomic<bool>* stop_;
  std::atomic<bool> closing_{false}, stopped_{false};
  int fifo_ = -1, read_end_ = -1, write_end_ = -1;
  std::thread thread_;
};

}  // namespace

struct file_source::impl {
  impl(int channels, int frame, int hop) : channels(channels), framer(channels, frame, hop) {}
  // Also when the constructor of file_source throws after the open (wrong channel count, rate, length): the
  // handle is closed here, not in ~file_source, which then never runs. The pump ends first, so its thread never
  // writes into a pipe whose reader is gone.
  ~impl() {
    pump.reset();
    if (file) sf_close(file);
  }
  impl(const impl&) = delete;
  impl& operator=(const impl&) = delete;
  SNDFILE* file = nullptr;
  std::unique_ptr<fifo_pump> pump;  // a named pipe as input
  std::unique_ptr<resampler> converter;
  bool file_done = false, converter_done = false, stopped = false, finished = false;
  int channels;
  hop_framer framer;
  std::vector<float> raw;      // interleaved, as read
  std::vector<float> pending;  // interleaved input not yet consumed by the converter
  std::vector<float> ready;    // interleaved samples at the configured rate, not yet framed
  std::vector<float> converted;
  std::size_t ready_pos = 0;     // frames consumed from `ready`
  std::int64_t announced = 0;    // frames the header announces (0: unknown)
  std::int64_t file_frames = 0;  // frames read from the file (before any conversion)
  std::string header_claim;      // what the header claims beyond the file's end, when it does
  std::string decode_error;      // set when the input ended early: truncated or corrupted data
  std::int64_t position = 0;     // stream samples given to the framer

  std::size_t ready_frames() const noexcept { return ready.size() / static_cast<std::size_t>(channels) - ready_pos; }
  bool exhausted() const noexcept { return file_done && (!converter || converter_done); }
  // At the end of the data: whether it all came (a decode error, a file cut short, a header that announces more
  // frames than came), recorded in decode_error.
  void check_complete() {
    const std::string kept = " (the frames before it are kept)";
    if (sf_error(file) != SF_ERR_NO_ERROR)
      decode_error = "decoding failed after " + std::to_string(file_frames) +
                     (announced > 0 ? " of " + std::to_string(announced) : std::string()) +
                     " samples per channel: " + sf_strerror(file) + kept;
    else if (announced > 0 && file_frames < announced)
      decode_error = "the audio data ends after " + std::to_string(file_frames) + " of the " +
                     std::to_string(announced) + " samples per channel its header announces (corrupted or cut short)" +
                     kept;
    else if (!header_claim.empty())
      decode_error =
          "the file is cut short: its header announces more audio data than it holds (libsndfile: " + header_claim +
          ")" + kept;
  }
};

file_source::file_source(const std::string& path, const settings& s, bool resample, const std::atomic<bool>* stop)
    : impl_(std::make_unique<impl>(s.num_channels, s.frame_samples, s.hop_samples)), rate_(s.sample_rate_hz) {
  auto fail = [&](const std::string& what) { throw input_error(diagnostic{path, 0, 0, "", "", what}); };
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0)
    fail(std::string("cannot open the input file (missing or unreadable): ") + std::strerror(errno));
  if (S_ISDIR(st.st_mode)) fail("is a directory, not an audio file (give a WAV or FLAC file)");
  int fd = -1;
  if (S_ISFIFO(st.st_mode)) {
    try {
      impl_->pump = std::make_unique<fifo_pump>(path, stop);
    } catch (const std::system_error& e) {
      fail(std::string("cannot open the named pipe: ") + e.code().message());
    }
    fd = impl_->pump->release_read_end();
  } else {
    fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK);  // O_NONBLOCK: a device never holds us here
    if (fd < 0) fail(std::string("cannot open the input file (missing or unreadable): ") + std::strerror(errno));
    ::fcntl(fd, F_SETFL, 0);
  }
  SF_INFO info{};
  impl_->file = sf_open_fd(fd, SFM_READ, &info, SF_TRUE);  // owns fd from here, even when it fails
  if (!impl_->file) {
    if (impl_->pump && impl_->pump->stopped())
      throw interrupted("stopped by SIGINT/SIGTERM before the named pipe " + path + " gave an audio header");
    fail(std::string("not a readable audio file (WAV, FLAC, ...): ") + sf_strerror(nullptr));
  }
  file_rate_ = info.samplerate;
  if (info.channels != s.num_channels)
    fail("the file has " + std::to_string(info.channels) +
         " channels but the config (jack.max_number_of_channel) has " + std::to_string(s.num_channels) +
         " microphones");
  if (info.frames <= 0) fail("the file holds no samples");
  impl_->announced = info.frames < SF_COUNT_MAX ? info.frames : 0;
  {
    // libsndfile shortens a data chunk whose size runs past the end of the file and says so only in its log
    // ("data : 2304000 (should be 1151940)"): a file cut short, which must not end as a clean end of input.
    char log[8192] = {};
    sf_command(impl_->file, SFC_GET_LOG_INFO, log, sizeof log);
    std::string text(log);
    for (std::size_t at = 0; at < text.size();) {
      const std::size_t eol = std::min(text.find('\n', at), text.size());
      const std::string l = text.substr(at, eol - at);
      // A size of 0 or 0xFFFFFFFF is a stream's "length unknown" (a WAV written to a pipe), not a claim.
      const std::size_t colon = l.find(':');
      const long long said = colon == std::string::npos ? 0 : std::strtoll(l.c_str() + colon + 1, nullptr, 0);
      if ((l.rfind("data", 0) == 0 || l.rfind("SSND", 0) == 0) && l.find("should be") != std::string::npos &&
          said > 0 && said < 0xFFFFFFF0LL)
        impl_->header_claim = l;
      at = eol + 1;
    }
  }
  double ratio = 1.0;
  if (std::abs(info.samplerate - s.sample_rate_hz) > 1e-6) {
    if (!resample)
      fail("the file's sample rate is " + std::to_string(info.samplerate) +
           " Hz but the config (jack.sample_rate) says " + std::to_string(static_cast<long>(s.sample_rate_hz)) +
           " Hz; pass --resample to convert it");
    ratio = s.sample_rate_hz / info.samplerate;
    impl_->converter = std::make_unique<resampler>(info.channels, ratio, resampler::quality::best);
  }
  const auto total = static_cast<std::int64_t>(std::llround(static_cast<double>(info.frames) * ratio));
  duration_s_ = static_cast<double>(total) / s.sample_rate_hz;
  if (total < s.frame_samples)
    fail("the file is shorter than one analysis frame (" + std::to_string(total) + " < " +
         std::to_string(s.frame_samples) + " samples, jack.capture_buffer_size)");
}

file_source::~file_source() = default;

frame_source::status file_source::next(audio_frame& out) {
  impl& m = *impl_;
  if (m.finished) return status::end;
  if (m.stopped) {
    m.finished = true;
    return status::end;
  }
  const auto ch = static_cast<std::size_t>(m.channels);
  // Reads a chunk, checks it, converts it when resampling, and appends it to `ready`.
  auto refill = [&] {
    constexpr sf_count_t chunk = 4096;
    if (m.ready_pos > 0) {
      m.ready.erase(m.ready.begin(), m.ready.begin() + static_cast<std::ptrdiff_t>(m.ready_pos * ch));
      m.ready_pos = 0;
    }
    m.raw.resize(static_cast<std::size_t>(chunk) * ch);
    sf_count_t got = 0;
    if (!m.file_done) {
      got = sf_readf_float(m.file, m.raw.data(), chunk);
      m.file_frames += got;
      if (got < chunk) {
        m.file_done = true;
        if (m.pump && m.pump->stopped())
          m.stopped = true;  // the stop ended the pipe: interrupted
        else
          m.check_complete();
      }
    }
    const auto got_values = static_cast<std::size_t>(got) * ch;
    sanitize_samples(m.raw.data(), got_values, counters_);
    if (!m.converter) {
      // `ready` is empty here (refill runs only when it is used up): the chunk becomes it without a copy.
      if (m.ready.empty()) {
        m.raw.resize(got_values);
        m.ready.swap(m.raw);
      } else {
        m.ready.insert(m.ready.end(), m.raw.begin(), m.raw.begin() + static_cast<std::ptrdiff_t>(got_values));
      }
      return;
    }
    m.pending.insert(m.pending.end(), m.raw.begin(), m.raw.begin() + static_cast<std::ptrdiff_t>(got_values));
    const std::size_t pending_frames = m.pending.size() / ch;
    m.converted.resize(static_cast<std::size_t>(static_cast<double>(pending_frames) * m.converter->ratio() + 64) * ch);
    const resampler::result r = m.converter->process(m.pending.data(), pending_frames, m.converted.data(),
                                                     m.converted.size() / ch, m.file_done);
    m.pending.erase(m.pending.begin(), m.pending.begin() + static_cast<std::ptrdiff_t>(r.used * ch));
    m.ready.insert(m.ready.end(), m.converted.begin(),
                   m.converted.begin() + static_cast<std::ptrdiff_t>(r.generated * ch));
    if (m.file_done && r.generated == 0 && m.pending.empty()) m.converter_done = true;
  };
  while (!m.framer.ready()) {
    if (m.ready_frames() == 0) {
      if (m.exhausted()) break;
      refill();
      continue;
    }
    const std::size_t n = std::min(m.framer.needed(), m.ready_frames());
    float* const* dst = m.framer.write_pointers();
    // Frame by frame, so that `ready` is read in order; each channel's samples land where they did.
    const float* src = m.ready.data() + m.ready_pos * ch;
    for (std::size_t i = 0; i < n; ++i, src += ch)
      for (std::size_t c = 0; c < ch; ++c) dst[c][i] = src[c];
    m.framer.commit(n, m.position, 0);
    m.position += static_cast<std::int64_t>(n);
    m.ready_pos += n;
    counters_.samples_read += static_cast<std::int64_t>(n);
  }
  if (m.framer.ready()) {
    m.framer.emit(out);
    return status::frame;
  }
  m.finished = true;
  if (m.framer.fresh() == 0) return status::end;  // the last frame already held the last sample
  m.framer.emit_padded(out);
  ++counters_.padded_frames;
  return status::frame;
}

void file_source::stop() noexcept { impl_->stopped = true; }

const char* file_source::end_reason() const noexcept {
  if (impl_->stopped) return nullptr;
  return impl_->decode_error.empty() ? "end_of_input" : "input_error";
}

std::string file_source::end_message() const { return impl_->decode_error; }

double file_source::audio_seconds() const noexcept { return static_cast<double>(counters_.samples_read) / rate_; }

void file_source::add_stats(nlohmann::json& j) const {
  j["samples"] = counters_.samples_read;
  j["dropped_samples"] = 0;
  j["xruns"] = 0;
  j["nan_samples_zeroed"] = counters_.nan_zeroed;
  j["clipped_samples"] = counters_.clipped;
  j["padded_frames"] = counters_.padded_frames;
}

}  // namespace earshot
