<!-- Textured roughness: roughconductor with bitmap alpha_u / alpha_v (one a colour image,
     read as its luminance), roughdielectric and roughplastic with a bitmap alpha, under the
     sky map and a spot light. -->
<scene version="3.0.0">
    <default name="spp" value="64"/>
    <default name="resx" value="128"/>
    <default name="resy" value="64"/>
    <integrator type="path">
        <integer name="max_depth" value="8"/>
    </integrator>
    <sensor type="perspective">
        <float name="fov" value="50"/>
        <transform name="to_world">
            <lookat origin="0, 1.8, 6.0" target="0, 0.7, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm">
            <integer name="width" value="$resx"/>
            <integer name="height" value="$resy"/>
            <rfilter type="tent"/>
        </film>
    </sensor>

    <emitter type="envmap">
        <string name="filename" value="sky.exr"/>
        <float name="scale" value="0.8"/>
    </emitter>
    <emitter type="spot">
        <transform name="to_world"><lookat origin="-2, 4, 3" target="0, 0.5, 0" up="0, 1, 0"/></transform>
        <rgb name="intensity" value="40, 36, 30"/>
        <float name="cutoff_angle" value="35"/>
    </emitter>

    <shape type="rectangle">
        <transform name="to_world"><scale value="8"/><rotate x="1" angle="-90"/></transform>
        <bsdf type="diffuse">
            <texture name="reflectance" type="checkerboard">
                <rgb name="color0" value="0.2"/>
                <rgb name="color1" value="0.5"/>
                <transform name="to_uv"><scale value="8"/></transform>
            </texture>
        </bsdf>
    </shape>

    <shape type="sphere">
        <point name="center" x="-1.9" y="0.8" z="0"/>
        <float name="radius" value="0.8"/>
        <bsdf type="roughconductor">
            <string name="material" value="Au"/>
            <texture name="alpha_u" type="bitmap">
                <string name="filename" value="bumps.exr"/>
            </texture>
            <texture name="alpha_v" type="bitmap">
                <string name="filename" value="ripples.png"/>
                <transform name="to_uv"><scale x="2" y="1"/></transform>
            </texture>
        </bsdf>
    </shape>
    <shape type="sphere">
        <point name="center" x="0" y="0.8" z="0"/>
        <float name="radius" value="0.8"/>
        <bsdf type="roughdielectric">
            <float name="int_ior" value="1.5"/>
            <texture name="alpha" type="bitmap">
                <string name="filename" value="ripples.png"/>
                <transform name="to_uv"><scale x="2" y="1"/></transform>
            </texture>
        </bsdf>
    </shape>
    <shape type="sphere">
        <point name="center" x="1.9" y="0.8" z="0"/>
        <float name="radius" value="0.8"/>
        <bsdf type="roughconductor">
            <string name="material" value="Cu"/>
            <string name="distribution" value="ggx"/>
            <texture name="alpha" type="bitmap">
                <string name="filename" value="bumps.exr"/>
                <transform name="to_uv"><scale x="3" y="2"/></transform>
            </texture>
        </bsdf>
    </shape>
</scene>
