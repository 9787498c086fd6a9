/* Test-only LD_PRELOAD shim: drops a seeded fraction of GigE Vision stream (GVSP) datagrams
 * on their way into the process, to prove that the camera code retries incomplete frames.
 *
 * Why a shim: Debian's arv-fake-gv-camera-0.8 (0.8.26) ignores its --gvsp-lost-ratio, and
 * nothing else on a loopback-only machine loses packets. Aravis 0.8.26's GV stream thread
 * reads its socket with recvmmsg() (g_socket_receive_messages) once the PF_PACKET ring is
 * disabled (ARV_GV_STREAM_OPTION_PACKET_SOCKET_DISABLED; root uses the ring otherwise and no
 * receive call is made). recvmsg, recvfrom and recv are covered too, for other GLib builds.
 *
 *   TL_UDP_LOSS=0.02       fraction of GVSP datagrams to drop (0..1; unset or 0: none)
 *   TL_UDP_LOSS_SEED=1     seed; the n-th GVSP datagram seen is dropped or not by a hash
 *                          of (seed, n), so a run is repeatable and thread-safe
 *   TL_UDP_LOSS_FIRST=24   also drop the first 24 GVSP datagrams: a blackout of whole
 *                          frames (no packet of them arrives), then the ratio applies
 *   TL_UDP_LOSS_VERBOSE=1  print the counts to stderr at exit
 *
 * A datagram counts as GVSP when it comes over IPv4 from a source port other than 3956
 * (GVCP, the control channel, which is never touched) and its 8-byte header names a GVSP
 * packet format (leader, trailer, payload, all-in, H.264, multizone, multipart, GenDC).
 * A test reads the counts through tl_udp_loss_stats(). Never installed. */

#define _GNU_SOURCE
#include <dlfcn.h>
#include <errno.h>
#include <netinet/in.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/uio.h>

#define GVCP_PORT 3956

static double loss_ratio = 0;
static uint64_t loss_seed = 1;
static uint64_t drop_first = 0;
static int active = 0; /* anything to drop at all; otherwise every call goes straight through */
static uint64_t n_seen = 0, n_dropped = 0;

typedef ssize_t (*recvmsg_fn)(int, struct msghdr*, int);
typedef int (*recvmmsg_fn)(int, struct mmsghdr*, unsigned int, int, struct timespec*);
typedef ssize_t (*recvfrom_fn)(int, void*, size_t, int, struct sockaddr*, socklen_t*);

static recvmsg_fn real_recvmsg;
static recvmmsg_fn real_recvmmsg;
static recvfrom_fn real_recvfrom;

static void report(void) {
  fprintf(stderr,
          "udp_loss: %llu GVSP datagrams seen, %llu dropped (%.4f; asked %.4f after the first "
          "%llu)\n",
          (unsigned long long)n_seen, (unsigned long long)n_dropped,
          n_seen ? (double)n_dropped / (double)n_seen : 0.0, loss_ratio,
          (unsigned long long)drop_first);
}

__attribute__((constructor)) static void init(void) {
  /* The POSIX way to turn dlsym's void* into a function pointer. */
  *(void**)&real_recvmsg = dlsym(RTLD_NEXT, "recvmsg");
  *(void**)&real_recvmmsg = dlsym(RTLD_NEXT, "recvmmsg");
  *(void**)&real_recvfrom = dlsym(RTLD_NEXT, "recvfrom");
  const char* ratio = getenv("TL_UDP_LOSS");
  const char* seed = getenv("TL_UDP_LOSS_SEED");
  if (ratio) loss_ratio = strtod(ratio, NULL);
  if (!(loss_ratio >= 0)) loss_ratio = 0;
  if (loss_ratio > 1) loss_ratio = 1;
  if (seed) loss_seed = strtoull(seed, NULL, 10);
  const char* first = getenv("TL_UDP_LOSS_FIRST");
  if (first) drop_first = strtoull(first, NULL, 10);
  active = loss_ratio > 0 || drop_first > 0;
  const char* verbose = getenv("TL_UDP_LOSS_VERBOSE");
  if (verbose && *verbose && strcmp(verbose, "0") != 0) atexit(report);
}

/* For tests: how many GVSP datagrams went past and how many of them were dropped. */
__attribute__((visibility("default"))) void tl_udp_loss_stats(unsigned long long* seen,
                                                              unsigned long long* dropped) {
  *seen = __atomic_load_n(&n_seen, __ATOMIC_RELAXED);
  *dropped = __atomic_load_n(&n_dropped, __ATOMIC_RELAXED);
}

static uint64_t splitmix64(uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

static int is_gvsp(const struct sockaddr_storage* from, socklen_t from_len, const uint8_t* head,
                   size_t len) {
  if (from_len < (socklen_t)sizeof(struct sockaddr_in) || from->ss_family != AF_INET) return 0;
  if (ntohs(((const struct sockaddr_in*)from)->sin_port) == GVCP_PORT) return 0;
  if (len < 8) return 0;
  const unsigned format = head[4] & 0x0f; /* the top bit flags extended ids */
  return format >= 1 && format <= 8;
}

/* Decides the fate of one GVSP datagram: 1 drop, 0 keep. */
static int drop_next(void) {
  const uint64_t n = __atomic_fetch_add(&n_seen, 1, __ATOMIC_RELAXED);
  if (n < drop_first) {
    __atomic_fetch_add(&n_dropped, 1, __ATOMIC_RELAXED);
    return 1;
  }
  const double u = (double)(splitmix64(loss_seed * 0x2545f4914f6cdd1dULL + n) >> 11) * 0x1p-53;
  if (u >= loss_ratio) return 0;
  __atomic_fetch_add(&n_dropped, 1, __ATOMIC_RELAXED);
  return 1;
}

/* First bytes of a received message, gathered from its iovecs. */
static size_t peek(const struct msghdr* m, size_t len, uint8_t* out, size_t want) {
  size_t got = 0;
  for (size_t i = 0; i < (size_t)m->msg_iovlen && got < want && got < len; ++i) {
    size_t n = m->msg_iov[i].iov_len;
    if (n > want - got) n = want - got;
    if (n > len - got) n = len - got;
    memcpy(out + got, m->msg_iov[i].iov_base, n);
    got += n;
  }
  return got;
}

/* Copies `len` bytes of message `src`'s data into message `dst`'s buffers (same layout, as
 * GLib gives every message of one call). Returns the bytes copied. */
static size_t copy_payload(const struct msghdr* src, struct msghdr* dst, size_t len) {
  size_t done = 0, si = 0, so = 0, di = 0, doff = 0;
  while (done < len && si < (size_t)src->msg_iovlen && di < (size_t)dst->msg_iovlen) {
    size_t n = src->msg_iov[si].iov_len - so;
    if (n > dst->msg_iov[di].iov_len - doff) n = dst->msg_iov[di].iov_len - doff;
    if (n > len - done) n = len - done;
    memmove((uint8_t*)dst->msg_iov[di].iov_base + doff, (uint8_t*)src->msg_iov[si].iov_base + so,
            n);
    done += n;
    so += n;
    doff += n;
    if (so == src->msg_iov[si].iov_len) ++si, so = 0;
    if (doff == dst->msg_iov[di].iov_len) ++di, doff = 0;
  }
  return done;
}

int recvmmsg(int fd, struct mmsghdr* msgs, unsigned int vlen, int flags, struct timespec* timeout) {
  if (!real_recvmmsg) init();
  if (!active || vlen == 0) return real_recvmmsg(fd, msgs, vlen, flags, timeout);
  /* Aravis passes no address buffers; lend some, to see each datagram's source port. */
  struct sockaddr_storage lent[64];
  if (vlen > 64) vlen = 64;
  void* names[64];
  socklen_t name_lens[64];
  for (;;) {
    for (unsigned i = 0; i < vlen; ++i) {
      names[i] = msgs[i].msg_hdr.msg_name;
      name_lens[i] = msgs[i].msg_hdr.msg_namelen;
      if (!names[i]) {
        msgs[i].msg_hdr.msg_name = &lent[i];
        msgs[i].msg_hdr.msg_namelen = sizeof lent[i];
      }
    }
    const int n = real_recvmmsg(fd, msgs, vlen, flags, timeout);
    int kept = 0;
    for (int i = 0; i < n; ++i) {
      struct msghdr* m = &msgs[i].msg_hdr;
      struct sockaddr_storage from;
      socklen_t from_len = m->msg_namelen < sizeof from ? m->msg_namelen : sizeof from;
      memcpy(&from, m->msg_name, from_len);
      uint8_t head[8];
      const size_t h = peek(m, msgs[i].msg_len, head, sizeof head);
      if (is_gvsp(&from, from_len, head, h) && drop_next()) continue;
      if (kept != i) {
        /* Slide the kept datagram down into the first free slot. */
        struct msghdr* d = &msgs[kept].msg_hdr;
        msgs[kept].msg_len = (unsigned)copy_payload(m, d, msgs[i].msg_len);
        d->msg_flags = m->msg_flags;
        if (names[kept]) {
          memcpy(d->msg_name, m->msg_name, from_len);
          d->msg_namelen = from_len;
        }
      }
      ++kept;
    }
    for (unsigned i = 0; i < vlen; ++i)
      if (!names[i]) {
        msgs[i].msg_hdr.msg_name = NULL;
        msgs[i].msg_hdr.msg_namelen = 0;
      } else if ((int)i >= kept) {
        msgs[i].msg_hdr.msg_namelen = name_lens[i];
      }
    /* Everything dropped: read again, which on a non-blocking socket (Aravis polls first)
     * reports EAGAIN like an empty socket would. */
    if (n <= 0 || kept > 0) return n <= 0 ? n : kept;
  }
}

ssize_t recvmsg(int fd, struct msghdr* m, int flags) {
  if (!real_recvmsg) init();
  if (!active) return real_recvmsg(fd, m, flags);
  struct sockaddr_storage lent;
  void* name = m->msg_name;
  for (;;) {
    if (!name) {
      m->msg_name = &lent;
      m->msg_namelen = sizeof lent;
    }
    const ssize_t n = real_recvmsg(fd, m, flags);
    struct sockaddr_storage from;
    socklen_t from_len = 0;
    if (n >= 0 && m->msg_name) {
      from_len = m->msg_namelen < sizeof from ? m->msg_namelen : sizeof from;
      memcpy(&from, m->msg_name, from_len);
    }
    if (!name) {
      m->msg_name = NULL;
      m->msg_namelen = 0;
    }
    if (n < 0 || (flags & MSG_PEEK)) return n;
    uint8_t head[8];
    const size_t h = peek(m, (size_t)n, head, sizeof head);
    if (!(is_gvsp(&from, from_len, head, h) && drop_next())) return n;
  }
}

static ssize_t filtered_recvfrom(int fd, void* buf, size_t len, int flags, struct sockaddr* addr,
                                 socklen_t* addr_len) {
  if (!real_recvfrom) init();
  if (!active || (flags & MSG_PEEK) || !buf)
    return real_recvfrom(fd, buf, len, flags, addr, addr_len);
  for (;;) {
    struct sockaddr_storage from;
    socklen_t from_len = sizeof from;
    const ssize_t n = real_recvfrom(fd, buf, len, flags, (struct sockaddr*)&from, &from_len);
    if (n < 0) return n;
    if (is_gvsp(&from, from_len, buf, (size_t)n) && drop_next()) continue;
    if (addr && addr_len) {
      const socklen_t copy = *addr_len < from_len ? *addr_len : from_len;
      memcpy(addr, &from, copy);
      *addr_len = from_len;
    }
    return n;
  }
}

/* With _GNU_SOURCE glibc declares the address as a transparent union (__SOCKADDR_ARG). */
ssize_t recvfrom(int fd, void* __restrict buf, size_t len, int flags, __SOCKADDR_ARG addr,
                 socklen_t* __restrict addr_len) {
  return filtered_recvfrom(fd, buf, len, flags, addr.__sockaddr__, addr_len);
}

ssize_t recv(int fd, void* buf, size_t len, int flags) {
  return filtered_recvfrom(fd, buf, len, flags, NULL, NULL);
}
