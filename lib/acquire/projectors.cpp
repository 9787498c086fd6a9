#include "acquire/projectors.h"

#include <xcb/xcb.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <thread>
#include <vector>

namespace tl::acquire {

// The window is drawn with xcb, the X protocol library, by hand, not with a toolkit (OpenCV
// highgui, SDL): a toolkit asks the window manager for "fullscreen" and scales the image to
// whatever window it is given, and the screen a projector hangs on often has no window
// manager. Under Xvfb, highgui's Qt window stretched a 256x192 pattern 1.56 times to 400x300
// and cut it off at the screen's edge. A projector needs each pattern pixel on one projector
// pixel, so this window is override-redirect (placed and sized here, not by a window
// manager), exactly the projector's resolution at its position, on top, without a cursor,
// and shows a server-side pixmap, which the X server repaints from by itself.
struct WindowProjector::Impl {
  std::string display;
  xcb_connection_t* c = nullptr;
  xcb_screen_t* screen = nullptr;
  xcb_window_t window = 0;
  xcb_pixmap_t pixmap = 0;
  xcb_gcontext_t gc = 0;
  xcb_cursor_t cursor = 0;
  // The screen's pixel layout: bytes per pixel, bytes per row (padded), channel shifts and
  // widths, byte order.
  int bytes_per_pixel = 4, scanline_pad = 32, row_bytes = 0;
  int shift[3] = {}, bits[3] = {};
  bool msb_first = false;
  std::uint32_t max_request_bytes = 0;
  std::vector<std::uint8_t> pixels;

  ~Impl() {
    if (!c) return;
    if (window) xcb_destroy_window(c, window);
    if (pixmap) xcb_free_pixmap(c, pixmap);
    if (gc) xcb_free_gc(c, gc);
    if (cursor) xcb_free_cursor(c, cursor);
    xcb_flush(c);
    xcb_disconnect(c);
  }

  [[noreturn]] void lost() const {
    throw Error("lost the connection to display " + quote(display),
                "check the projector's display connection and its X server");
  }

  // Waits until the server has handled every request sent (one round trip), and turns an
  // X error among their replies into a tl::Error naming `what`.
  void sync(const std::string& what) {
    std::free(xcb_get_input_focus_reply(c, xcb_get_input_focus(c), nullptr));
    if (xcb_connection_has_error(c)) lost();
    while (xcb_generic_event_t* ev = xcb_poll_for_event(c)) {
      const bool is_error = ev->response_type == 0;
      const int code = is_error ? reinterpret_cast<xcb_generic_error_t*>(ev)->error_code : 0;
      std::free(ev);
      if (is_error)
        throw Error("display " + quote(display) + " refused " + what + " (X error " +
                        std::to_string(code) + ")",
                    "check the projector's X server (xdpyinfo) and its screen's depth");
    }
  }

  void layout() {
    const xcb_setup_t* setup = xcb_get_setup(c);
    msb_first = setup->image_byte_order == XCB_IMAGE_ORDER_MSB_FIRST;
    const xcb_visualtype_t* visual = nullptr;
    for (auto d = xcb_screen_allowed_depths_iterator(screen); d.rem; xcb_depth_next(&d))
      for (auto v = xcb_depth_visuals_iterator(d.data); v.rem; xcb_visualtype_next(&v))
        if (v.data->visual_id == screen->root_visual) visual = v.data;
    int bits_per_pixel = 0;
    for (auto f = xcb_setup_pixmap_formats_iterator(setup); f.rem; xcb_format_next(&f))
      if (f.data->depth == screen->root_depth) {
        bits_per_pixel = f.data->bits_per_pixel;
        scanline_pad = f.data->scanline_pad;
      }
    const std::uint32_t masks[3] = {visual ? visual->red_mask : 0, visual ? visual->green_mask : 0,
                                    visual ? visual->blue_mask : 0};
    for (int k = 0; k < 3; ++k) {
      std::uint32_t m = masks[k];
      while (m && !(m & 1)) m >>= 1, ++shift[k];
      while (m & 1) m >>= 1, ++bits[k];
    }
    if (!visual || visual->_class != XCB_VISUAL_CLASS_TRUE_COLOR || bits_per_pixel % 8 ||
        bits_per_pixel < 24 || bits[0] < 8 || bits[1] < 8 || bits[2] < 8)
      throw Error("display " + quote(display) + "'s screen is " +
                      std::to_string(screen->root_depth) +
                      "-bit, not 24-bit true colour: patterns would lose grey levels",
                  "run the projector's screen at 24-bit colour (Xorg: DefaultDepth 24)");
    bytes_per_pixel = bits_per_pixel / 8;
    max_request_bytes = xcb_get_maximum_request_length(c) * 4u;
  }

  // 8-bit grey values of one row, to screen pixels.
  void pack(const std::uint8_t* grey, int w, std::uint8_t* out) const {
    for (int x = 0; x < w; ++x, out += bytes_per_pixel) {
      std::uint32_t v = 0;
      for (int k = 0; k < 3; ++k)  // 8 bits scaled to the channel's width
        v |= (std::uint32_t(grey[x]) * ((1u << bits[k]) - 1) / 255u) << shift[k];
      for (int b = 0; b < bytes_per_pixel; ++b)
        out[b] = std::uint8_t(v >> 8 * (msb_first ? bytes_per_pixel - 1 - b : b));
    }
  }

  // Uploads the screen pixels into the pixmap in bands that fit one request, and has the
  // window repaint itself from it.
  void draw(int w, int h) {
    const std::uint32_t header = 28;  // PutImage request header, with room to spare
    const int rows = std::max<int>(
        1, int((std::max<std::uint32_t>(max_request_bytes, header + row_bytes) - header) /
               std::uint32_t(row_bytes)));
    for (int y = 0; y < h; y += rows) {
      const int n = std::min(rows, h - y);
      xcb_put_image(c, XCB_IMAGE_FORMAT_Z_PIXMAP, pixmap, gc, std::uint16_t(w), std::uint16_t(n),
                    0, std::int16_t(y), 0, screen->root_depth, std::uint32_t(n) * row_bytes,
                    pixels.data() + std::size_t(y) * row_bytes);
    }
    xcb_clear_area(c, 0, window, 0, 0, 0, 0);
    const std::uint32_t above = XCB_STACK_MODE_ABOVE;
    xcb_configure_window(c, window, XCB_CONFIG_WINDOW_STACK_MODE, &above);
  }
};

bool WindowProjectorOptions::IsValid(std::string* error) const {
  auto fail = [error](std::string m) {
    *error = std::move(m);
    return false;
  };
  if (resolution.w < 1 || resolution.h < 1 || resolution.w > 32767 || resolution.h > 32767)
    return fail("the projector resolution must be 1..32767 pixels a side, got " +
                to_string(resolution));
  if (x < 0 || y < 0 || x > 32767 || y > 32767)
    return fail("the projector position must be 0..32767, got " + std::to_string(x) + ", " +
                std::to_string(y));
  if (!(refresh_hz > 0) || !std::isfinite(refresh_hz))
    return fail("the projector refresh rate must be positive");
  if (!(settle_s >= 0) || !std::isfinite(settle_s))
    return fail("the projector settle time must not be negative");
  if (window_name.empty()) return fail("the projector window needs a name");
  return true;
}

WindowProjector::WindowProjector(const WindowProjectorOptions& opt)
    : opt_(opt), impl_(std::make_unique<Impl>()) {
  if (std::string why; !opt.IsValid(&why)) throw UsageError("projector: " + why);
  const char* env = std::getenv("DISPLAY");
  Impl& m = *impl_;
  m.display = !opt.display.empty() ? opt.display : env ? env : "";
  const std::string hint =
      "start the projector's X server, allow this user on it (xhost, XAUTHORITY), or use "
      "NoProjector when another program drives the projector";
  if (m.display.empty())
    throw Error("cannot open display: none given and DISPLAY is not set", hint);
  int screen_number = 0;
  m.c = xcb_connect(m.display.c_str(), &screen_number);
  if (xcb_connection_has_error(m.c)) {
    xcb_disconnect(m.c);
    m.c = nullptr;
    throw Error("cannot open display " + quote(m.display), hint);
  }
  auto it = xcb_setup_roots_iterator(xcb_get_setup(m.c));
  for (int i = 0; i < screen_number && it.rem; ++i) xcb_screen_next(&it);
  if (!it.rem) throw Error("display " + quote(m.display) + " has no such screen", hint);
  m.screen = it.data;
  const Size res = opt.resolution;
  const Size on{m.screen->width_in_pixels, m.screen->height_in_pixels};
  if (opt.x + res.w > on.w || opt.y + res.h > on.h)
    throw Error("the projector's " + to_string(res) + " window at " + std::to_string(opt.x) +
                    ", " + std::to_string(opt.y) + " does not fit on display " +
                    quote(m.display) + "'s " + to_string(on) + " screen",
                "give the projector's resolution (its monitor's mode) and the position of its "
                "monitor on that screen (xrandr lists both)");
  m.layout();
  const int pad = std::max(8, m.scanline_pad);
  m.row_bytes = (res.w * m.bytes_per_pixel * 8 + pad - 1) / pad * pad / 8;
  m.pixels.assign(std::size_t(m.row_bytes) * res.h, 0);

  m.pixmap = xcb_generate_id(m.c);
  xcb_create_pixmap(m.c, m.screen->root_depth, m.pixmap, m.screen->root, std::uint16_t(res.w),
                    std::uint16_t(res.h));
  m.gc = xcb_generate_id(m.c);
  xcb_create_gc(m.c, m.gc, m.pixmap, 0, nullptr);
  // An invisible cursor: a 1x1 bitmap, cleared (a new pixmap's contents are undefined), as
  // both its image and its empty mask.
  const xcb_pixmap_t bit = xcb_generate_id(m.c);
  xcb_create_pixmap(m.c, 1, bit, m.screen->root, 1, 1);
  const xcb_gcontext_t clear = xcb_generate_id(m.c);
  const std::uint32_t zero = 0;
  xcb_create_gc(m.c, clear, bit, XCB_GC_FOREGROUND, &zero);
  const xcb_rectangle_t pixel{0, 0, 1, 1};
  xcb_poly_fill_rectangle(m.c, bit, clear, 1, &pixel);
  xcb_free_gc(m.c, clear);
  m.cursor = xcb_generate_id(m.c);
  xcb_create_cursor(m.c, m.cursor, bit, bit, 0, 0, 0, 0, 0, 0, 0, 0);
  xcb_free_pixmap(m.c, bit);

  m.window = xcb_generate_id(m.c);
  // Values in the order of their mask bits.
  const std::uint32_t values[] = {m.pixmap, 1, m.cursor};
  xcb_create_window(m.c, XCB_COPY_FROM_PARENT, m.window, m.screen->root, std::int16_t(opt.x),
                    std::int16_t(opt.y), std::uint16_t(res.w), std::uint16_t(res.h), 0,
                    XCB_WINDOW_CLASS_INPUT_OUTPUT, m.screen->root_visual,
                    XCB_CW_BACK_PIXMAP | XCB_CW_OVERRIDE_REDIRECT | XCB_CW_CURSOR, values);
  xcb_change_property(m.c, XCB_PROP_MODE_REPLACE, m.window, XCB_ATOM_WM_NAME, XCB_ATOM_STRING, 8,
                      std::uint32_t(opt.window_name.size()), opt.window_name.data());
  m.draw(res.w, res.h);  // black, before the window appears
  xcb_map_window(m.c, m.window);
  m.sync("the projector window");
  show(cv::Mat::zeros(res.h, res.w, CV_8UC1));
}

WindowProjector::~WindowProjector() = default;

void WindowProjector::show(const cv::Mat& image) {
  if ((image.type() != CV_8UC1 && image.type() != CV_16UC1) || image.cols != opt_.resolution.w ||
      image.rows != opt_.resolution.h)
    throw Error("cannot project a " + std::to_string(image.cols) + "x" +
                    std::to_string(image.rows) + " image of type " + cv::typeToString(image.type()),
                "patterns must be 8- or 16-bit single-channel images at the projector's " +
                    to_string(opt_.resolution));
  Impl& m = *impl_;
  if (xcb_connection_has_error(m.c)) m.lost();
  std::vector<std::uint8_t> grey(std::size_t(image.cols));
  for (int y = 0; y < image.rows; ++y) {
    if (image.depth() == CV_8U) {
      std::memcpy(grey.data(), image.ptr<std::uint8_t>(y), grey.size());
    } else {
      const std::uint16_t* row = image.ptr<std::uint16_t>(y);
      for (int x = 0; x < image.cols; ++x)  // nearest of the 256 levels
        grey[x] = std::uint8_t((std::uint32_t(row[x]) * 255u + 32767u) / 65535u);
    }
    m.pack(grey.data(), image.cols, m.pixels.data() + std::size_t(y) * m.row_bytes);
  }
  m.draw(image.cols, image.rows);
  m.sync("a pattern");
  std::this_thread::sleep_for(std::chrono::duration<double>(opt_.settle_s));
}

NoProjector::NoProjector(double refresh_hz, Size resolution)
    : refresh_hz_(refresh_hz), resolution_(resolution) {
  if (!(refresh_hz > 0) || !std::isfinite(refresh_hz))
    throw UsageError("the projector refresh rate must be positive, got " +
                     std::to_string(refresh_hz));
}

}  // namespace tl::acquire
