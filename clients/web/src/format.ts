// Text exactly as the C++ tools print it, so `node cli.mjs` and `inbetween client` diff clean:
// float32 values by their shortest text (std::to_chars, tools/frame_json.h's float_text), JSON
// numbers as nlohmann-json dumps doubles (its Grisu2 digits and its layout: "4.0", "1e-05"),
// and printf's "%.3f".

// The shortest decimal digits that read back as x and the power of ten of the first digit:
// x = 0.DIGITS × 10^(point). float32: read back through Math.fround; else as a double.
interface Decimal {
  negative: boolean;
  digits: string;
  point: number;  // the position of the decimal point relative to the first digit
}

function parseExponential(text: string): Decimal {
  // "-1.2345e-7" → digits 12345, point -6.
  const negative = text.startsWith("-");
  const body = negative ? text.slice(1) : text;
  const [mantissa, exponent] = body.split("e");
  const digits = mantissa.replace(".", "").replace(/0+$/, "") || "0";
  return { negative, digits, point: Number(exponent) + 1 };
}

// The exact decimal digits of a finite double, f = 0.DIGITS × 10^point (a double is m · 2^e,
// and m · 2^e = m · 5^-e / 10^-e for e < 0).
function exactDecimal(f: number): { digits: string; point: number } {
  const bits = new BigUint64Array(new Float64Array([Math.abs(f)]).buffer)[0];
  const exponentBits = Number(bits >> 52n);
  const fraction = bits & ((1n << 52n) - 1n);
  const m = exponentBits ? fraction + (1n << 52n) : fraction;
  const e = (exponentBits || 1) - 1075;
  if (e >= 0) {
    const text = (m << BigInt(e)).toString();
    return { digits: text, point: text.length };
  }
  const text = (m * 5n ** BigInt(-e)).toString();
  return { digits: text, point: text.length + e };
}

// Whether f lies exactly halfway between two decimals of `precision` significant digits.
function isTie(f: number, precision: number): boolean {
  const { digits } = exactDecimal(f);
  const rest = digits.slice(precision).replace(/0+$/, "");
  return rest === "5";
}

function shortestFloat32(f: number): Decimal {
  // Among the shortest digit strings that round to f, std::to_chars (Ryu) takes the closest,
  // the even one on an exact tie (toExponential takes the larger): the correctly rounded
  // p-digit string is the closest p-digit one, but where the float's rounding interval is
  // lopsided (at a power of two) a neighbour may round back when it does not.
  for (let precision = 1; precision <= 9; ++precision) {
    const nearest = f.toExponential(precision - 1);
    const [mantissa, exponent] = nearest.split("e");
    const sign = mantissa.startsWith("-") ? -1 : 1;
    const units = Number(mantissa.replace("-", "").replace(".", ""));
    if (Math.fround(Number(nearest)) === f) {
      if (units % 2 === 1 && isTie(f, precision)) {
        const even = `${sign * (units - 1)}e${Number(exponent) - (precision - 1)}`;
        if (Math.fround(Number(even)) === f) return parseExponential(Number(even).toExponential());
      }
      return parseExponential(nearest);
    }
    for (const step of [-1, 1]) {
      const candidate = `${sign * (units + step)}e${Number(exponent) - (precision - 1)}`;
      if (Math.fround(Number(candidate)) === f) {
        return parseExponential(Number(candidate).toExponential());
      }
    }
  }
  return parseExponential(f.toExponential());
}

function zeros(n: number): string {
  return "0".repeat(Math.max(0, n));
}

// printf's %e exponent: a sign and at least two digits.
function exponentText(e: number): string {
  return (e < 0 ? "-" : "+") + String(Math.abs(e)).padStart(2, "0");
}

// std::to_chars(float) without a format: the shorter of fixed and scientific notation of the
// shortest round-trip digits, fixed on a tie.
export function floatText(value: number): string {
  const f = Math.fround(value);
  if (Number.isNaN(f)) return "nan";
  if (!Number.isFinite(f)) return f < 0 ? "-inf" : "inf";
  if (f === 0) return Object.is(f, -0) ? "-0" : "0";
  const { negative, digits, point } = shortestFloat32(f);
  const k = digits.length;
  let fixed: string;
  // Fixed notation spells out an integer's every digit (123456792, not 123456790).
  if (point >= k) {
    fixed = Number.isInteger(f) ? BigInt(Math.abs(f)).toString() : digits + zeros(point - k);
  }
  else if (point > 0) fixed = `${digits.slice(0, point)}.${digits.slice(point)}`;
  else fixed = `0.${zeros(-point)}${digits}`;
  const scientific =
      (k > 1 ? `${digits[0]}.${digits.slice(1)}` : digits) + "e" + exponentText(point - 1);
  const sign = negative ? "-" : "";
  return sign + (scientific.length < fixed.length ? scientific : fixed);
}

// nlohmann-json's digits of a double: Grisu2 (dtoa_impl::grisu2 in its to_chars.hpp), ported
// with BigInt for its 64-bit arithmetic. Its digits round-trip but are not always the shortest
// (5.3290705182007514e-15, where JavaScript says 5.329070518200751e-15), so only its own
// algorithm prints what it prints.
const MASK64 = (1n << 64n) - 1n;

interface DiyFp {
  f: bigint;
  e: number;
}

function mul(x: DiyFp, y: DiyFp): DiyFp {
  const M32 = 0xffffffffn;
  const uLo = x.f & M32, uHi = x.f >> 32n, vLo = y.f & M32, vHi = y.f >> 32n;
  const p0 = uLo * vLo, p1 = uLo * vHi, p2 = uHi * vLo, p3 = uHi * vHi;
  let q = (p0 >> 32n) + (p1 & M32) + (p2 & M32);
  q += 1n << 31n;  // round, ties up
  const h = (p3 + (p2 >> 32n) + (p1 >> 32n) + (q >> 32n)) & MASK64;
  return { f: h, e: x.e + y.e + 64 };
}

function normalize(x: DiyFp): DiyFp {
  let { f, e } = x;
  while (f >> 63n === 0n) {
    f <<= 1n;
    --e;
  }
  return { f, e };
}

// Grisu's cached powers of ten, c = f · 2^e ≈ 10^k for k = -300, -292, …, 324.
const CACHED_POWERS: [bigint, number][] = [
  [0xAB70FE17C79AC6CAn, -1060],
  [0xFF77B1FCBEBCDC4Fn, -1034],
  [0xBE5691EF416BD60Cn, -1007],
  [0x8DD01FAD907FFC3Cn, -980],
  [0xD3515C2831559A83n, -954],
  [0x9D71AC8FADA6C9B5n, -927],
  [0xEA9C227723EE8BCBn, -901],
  [0xAECC49914078536Dn, -874],
  [0x823C12795DB6CE57n, -847],
  [0xC21094364DFB5637n, -821],
  [0x9096EA6F3848984Fn, -794],
  [0xD77485CB25823AC7n, -768],
  [0xA086CFCD97BF97F4n, -741],
  [0xEF340A98172AACE5n, -715],
  [0xB23867FB2A35B28En, -688],
  [0x84C8D4DFD2C63F3Bn, -661],
  [0xC5DD44271AD3CDBAn, -635],
  [0x936B9FCEBB25C996n, -608],
  [0xDBAC6C247D62A584n, -582],
  [0xA3AB66580D5FDAF6n, -555],
  [0xF3E2F893DEC3F126n, -529],
  [0xB5B5ADA8AAFF80B8n, -502],
  [0x87625F056C7C4A8Bn, -475],
  [0xC9BCFF6034C13053n, -449],
  [0x964E858C91BA2655n, -422],
  [0xDFF9772470297EBDn, -396],
  [0xA6DFBD9FB8E5B88Fn, -369],
  [0xF8A95FCF88747D94n, -343],
  [0xB94470938FA89BCFn, -316],
  [0x8A08F0F8BF0F156Bn, -289],
  [0xCDB02555653131B6n, -263],
  [0x993FE2C6D07B7FACn, -236],
  [0xE45C10C42A2B3B06n, -210],
  [0xAA242499697392D3n, -183],
  [0xFD87B5F28300CA0En, -157],
  [0xBCE5086492111AEBn, -130],
  [0x8CBCCC096F5088CCn, -103],
  [0xD1B71758E219652Cn, -77],
  [0x9C40000000000000n, -50],
  [0xE8D4A51000000000n, -24],
  [0xAD78EBC5AC620000n, 3],
  [0x813F3978F8940984n, 30],
  [0xC097CE7BC90715B3n, 56],
  [0x8F7E32CE7BEA5C70n, 83],
  [0xD5D238A4ABE98068n, 109],
  [0x9F4F2726179A2245n, 136],
  [0xED63A231D4C4FB27n, 162],
  [0xB0DE65388CC8ADA8n, 189],
  [0x83C7088E1AAB65DBn, 216],
  [0xC45D1DF942711D9An, 242],
  [0x924D692CA61BE758n, 269],
  [0xDA01EE641A708DEAn, 295],
  [0xA26DA3999AEF774An, 322],
  [0xF209787BB47D6B85n, 348],
  [0xB454E4A179DD1877n, 375],
  [0x865B86925B9BC5C2n, 402],
  [0xC83553C5C8965D3Dn, 428],
  [0x952AB45CFA97A0B3n, 455],
  [0xDE469FBD99A05FE3n, 481],
  [0xA59BC234DB398C25n, 508],
  [0xF6C69A72A3989F5Cn, 534],
  [0xB7DCBF5354E9BECEn, 561],
  [0x88FCF317F22241E2n, 588],
  [0xCC20CE9BD35C78A5n, 614],
  [0x98165AF37B2153DFn, 641],
  [0xE2A0B5DC971F303An, 667],
  [0xA8D9D1535CE3B396n, 694],
  [0xFB9B7CD9A4A7443Cn, 720],
  [0xBB764C4CA7A44410n, 747],
  [0x8BAB8EEFB6409C1An, 774],
  [0xD01FEF10A657842Cn, 800],
  [0x9B10A4E5E9913129n, 827],
  [0xE7109BFBA19C0C9Dn, 853],
  [0xAC2820D9623BF429n, 880],
  [0x80444B5E7AA7CF85n, 907],
  [0xBF21E44003ACDD2Dn, 933],
  [0x8E679C2F5E44FF8Fn, 960],
  [0xD433179D9C8CB841n, 986],
  [0x9E19DB92B4E31BA9n, 1013]
];

function grisu2Round(digits: number[], dist: bigint, delta: bigint, rest: bigint, tenK: bigint): void {
  while (rest < dist && delta - rest >= tenK &&
         (rest + tenK < dist || dist - rest > rest + tenK - dist)) {
    digits[digits.length - 1]--;
    rest += tenK;
  }
}

function grisu2(value: number): Decimal {
  const bits = new BigUint64Array(new Float64Array([value]).buffer)[0];
  const E = Number(bits >> 52n);
  const F = bits & ((1n << 52n) - 1n);
  const v: DiyFp = E === 0 ? { f: F, e: 1 - 1075 } : { f: F + (1n << 52n), e: E - 1075 };
  const lowerBoundaryIsCloser = F === 0n && E > 1;
  const mPlus = normalize({ f: 2n * v.f + 1n, e: v.e - 1 });
  const mMinusRaw = lowerBoundaryIsCloser ? { f: 4n * v.f - 1n, e: v.e - 2 } : { f: 2n * v.f - 1n, e: v.e - 1 };
  const mMinus = { f: (mMinusRaw.f << BigInt(mMinusRaw.e - mPlus.e)) & MASK64, e: mPlus.e };
  const w0 = normalize(v);
  // The cached power that brings the exponent into [-60, -32].
  const f = -60 - mPlus.e - 1;
  const k = Math.trunc((f * 78913) / (1 << 18)) + (f > 0 ? 1 : 0);
  const index = Math.trunc((300 + k + 7) / 8);
  const [cf, ce] = CACHED_POWERS[index];
  const c = { f: cf, e: ce };
  const w = mul(w0, c), wMinus = mul(mMinus, c), wPlus = mul(mPlus, c);
  const Mminus = { f: wMinus.f + 1n, e: wMinus.e };
  const Mplus = { f: wPlus.f - 1n, e: wPlus.e };
  let decimalExponent = -(index * 8 - 300);
  // grisu2_digit_gen
  let delta = Mplus.f - Mminus.f;
  let dist = Mplus.f - w.f;
  const shift = BigInt(-Mplus.e);
  const one = 1n << shift;
  let p1 = Number(Mplus.f >> shift);
  let p2 = Mplus.f & (one - 1n);
  let pow10 = 1, n = 1;
  while (pow10 * 10 <= p1 && n < 10) {
    pow10 *= 10;
    ++n;
  }
  const digits: number[] = [];
  while (n > 0) {
    digits.push(Math.floor(p1 / pow10));
    p1 %= pow10;
    --n;
    const rest = (BigInt(p1) << shift) + p2;
    if (rest <= delta) {
      decimalExponent += n;
      grisu2Round(digits, dist, delta, rest, BigInt(pow10) << shift);
      return { negative: false, digits: digits.join(""), point: digits.length + decimalExponent };
    }
    pow10 /= 10;
  }
  let m = 0;
  for (;;) {
    p2 = (p2 * 10n) & MASK64;
    digits.push(Number(p2 >> shift));
    p2 &= one - 1n;
    ++m;
    delta = (delta * 10n) & MASK64;
    dist = (dist * 10n) & MASK64;
    if (p2 <= delta) break;
  }
  decimalExponent -= m;
  grisu2Round(digits, dist, delta, p2, one);
  return { negative: false, digits: digits.join(""), point: digits.length + decimalExponent };
}

// nlohmann-json's layout of the digits of a double (dtoa_impl::format_buffer with its limits
// for double: decimal notation for 1e-4 ≤ |v| < 1e15, else d.ddde±XX; always a point).
function nlohmannLayout({ negative, digits, point }: Decimal): string {
  const k = digits.length;
  const n = point;
  const maxExp = 15, minExp = -4;
  let text: string;
  if (k <= n && n <= maxExp) text = `${digits}${zeros(n - k)}.0`;
  else if (n > 0 && n <= maxExp) text = `${digits.slice(0, n)}.${digits.slice(n)}`;
  else if (n > minExp && n <= 0) text = `0.${zeros(-n)}${digits}`;
  else text = (k > 1 ? `${digits[0]}.${digits.slice(1)}` : digits) + "e" + exponentText(n - 1);
  return (negative ? "-" : "") + text;
}

// A double as nlohmann-json dumps it ("null" for NaN and infinities, as it does).
export function jsonDouble(value: number): string {
  if (!Number.isFinite(value)) return "null";
  if (value === 0) return Object.is(value, -0) ? "-0.0" : "0.0";
  const decimal = grisu2(Math.abs(value));
  decimal.negative = value < 0;
  return nlohmannLayout(decimal);
}

// A float32 value as frame_json.h prints it: tidy(f), the double its shortest text reads as.
export function jsonFloat(value: number): string {
  const f = Math.fround(value);
  if (!Number.isFinite(f)) return "null";
  return jsonDouble(Number(floatText(f)));
}

export function jsonString(text: string): string {
  // JSON.stringify escapes what nlohmann-json escapes (", \, \b \f \n \r \t, other control
  // characters as \u00xx) and leaves other characters as UTF-8, as ensure_ascii=false does.
  return JSON.stringify(text);
}

// printf("%.3f", x): toFixed rounds the exact value as printf does, except an exact tie, which
// toFixed rounds up and glibc to even. The ties are the odd multiples of 1/16 (x · 1000 has a
// fraction of exactly .5 only for those binary values); -0 keeps its sign.
export function fixed3(x: number): string {
  if (!Number.isFinite(x)) return Number.isNaN(x) ? "nan" : x < 0 ? "-inf" : "inf";
  const negative = x < 0 || Object.is(x, -0);
  const magnitude = Math.abs(x);
  let text = magnitude.toFixed(3);
  const sixteenths = magnitude * 16;  // exact: a power of two
  if (Number.isInteger(sixteenths) && sixteenths % 2 === 1 && magnitude < 2 ** 40) {
    const thousandths = Math.floor(magnitude * 1000);  // 62.5 · odd: the floor is exact
    text = ((thousandths % 2 === 0 ? thousandths : thousandths + 1) / 1000).toFixed(3);
  }
  return (negative ? "-" : "") + text;
}
